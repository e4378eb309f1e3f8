"""The console's web server: Bokeh's server (on tornado) serving the panel and its assets.

Every script and style the page needs is served by the server itself from the bokeh package
(its ``/static`` route), so the console works with no network. It listens on ``host`` (127.0.0.1
unless told otherwise) and, with a token, admits only requests carrying it
(:mod:`ccpp_cosim.console.access`).
"""

from __future__ import annotations

import asyncio
import socket
import threading

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.server.server import Server

try:  # bokeh imports pandas on first use, if it is there; from two threads at once that fails
    import pandas  # noqa: F401
except ImportError:
    pass

from ccpp_cosim.console.access import LOCALHOST, TokenAuth, check_token
from ccpp_cosim.console.panel import make_document
from ccpp_cosim.console.session import ConsoleSession


def _origins(host: str, port: int) -> list[str]:
    if host in ("0.0.0.0", "::", ""):
        return ["*"]
    names = {host, "localhost", LOCALHOST} if host == LOCALHOST else {host}
    return [f"{name}:{port}" for name in sorted(names)]


def _free_port(host: str) -> int:
    """A port free on ``host`` now (the websocket origins must name it before the server
    binds)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


class ConsoleServer:
    """The panel of ``session`` served on ``host``:``port`` (0: any free port)."""

    def __init__(self, session: ConsoleSession, host: str = LOCALHOST, port: int = 0,
                 token: str | None = None) -> None:
        check_token(host, token)
        self.session = session
        self.host = host
        self.token = token
        self._requested_port = port
        self.server: Server | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._failure: BaseException | None = None

    @property
    def url(self) -> str:
        assert self.server is not None
        host = LOCALHOST if self.host in ("0.0.0.0", "::", "") else self.host
        query = f"?token={self.token}" if self.token else ""
        return f"http://{host}:{self.server.port}/{query}"

    def _make_server(self) -> Server:
        extra = {"auth_provider": TokenAuth(self.token)} if self.token else {}
        port = self._requested_port or _free_port(self.host)
        return Server({"/": Application(FunctionHandler(make_document(self.session)))},
                      address=self.host, port=port, num_procs=1,
                      allow_websocket_origin=_origins(self.host, port),
                      unused_session_lifetime_milliseconds=2000,
                      check_unused_sessions_milliseconds=500, **extra)

    def serve_forever(self) -> None:
        """Serve in this thread until :meth:`shutdown` (from another thread)."""
        self.server = self._make_server()
        self.server.start()
        self._ready.set()
        self.server.io_loop.start()

    def start_in_thread(self) -> ConsoleServer:
        """Serve from a thread of its own; returns once the address is known."""
        def run() -> None:
            asyncio.set_event_loop(asyncio.new_event_loop())
            try:
                self.serve_forever()
            except BaseException as error:  # noqa: BLE001 - reported to the starting thread
                self._failure = error
                self._ready.set()

        self._thread = threading.Thread(target=run, name="console-server", daemon=True)
        self._thread.start()
        self._ready.wait(30)
        if self._failure is not None:
            raise self._failure
        return self

    def shutdown(self) -> None:
        server = self.server
        if server is None:
            return
        loop = server.io_loop

        def stop() -> None:
            server.stop()
            loop.stop()
        loop.add_callback(stop)
        if self._thread is not None:
            self._thread.join(10)
