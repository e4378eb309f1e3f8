"""Who may see and who may steer: the token, the one controlling client, its liveness.

- Bound to 127.0.0.1 the console needs no token (a token given is still required); bound to
  any other address (``--host``) it refuses to start without one (:func:`check_token`). With a
  token every page request must carry it (``?token=…``, then a same-site cookie for the page's
  own websocket); a request without it gets 403 (:class:`TokenAuth`).
- One client controls at a time (:class:`ControlSeat`): the first page to open takes the seat,
  every other watches read-only until the seat is free (the controlling page was closed, or it
  went silent) and it takes control. Commands from a client that does not hold the seat are
  refused, whatever its page shows.
- The controlling page sends a heartbeat every :data:`HEARTBEAT_PERIOD`; a seat not heard from
  for ``silence`` [s] is free, and during a hardware-in-the-loop run the console makes the rig
  safe (an emergency stop) when that happens.
"""

from __future__ import annotations

import hmac
import threading
import time
from collections.abc import Callable

from bokeh.server.auth_provider import AuthProvider
from tornado.web import RequestHandler

HEARTBEAT_PERIOD = 0.25   # s, the page's heartbeat
DEFAULT_SILENCE = 2.0     # s, a controlling client silent this long loses the seat
TOKEN_MIN_LENGTH = 16     # characters
COOKIE = "ccpp_console_token"
LOCALHOST = "127.0.0.1"


def check_token(host: str, token: str | None) -> None:
    """ValueError (one line) where the address and token do not go together."""
    if token is not None and len(token) < TOKEN_MIN_LENGTH:
        raise ValueError(f"--token: {len(token)} characters; give at least {TOKEN_MIN_LENGTH} "
                         "(e.g. python -c 'import secrets; print(secrets.token_urlsafe())')")
    if host != LOCALHOST and token is None:
        raise ValueError(f"--host {host}: serving beyond 127.0.0.1 needs --token")


def token_matches(expected: str, given: str | None) -> bool:
    return given is not None and hmac.compare_digest(expected.encode(), given.encode())


class _Refused(RequestHandler):
    def get(self) -> None:
        self.set_status(403)
        self.finish("ccpp-cosim console: this page needs its token (?token=...)\n")


class TokenAuth(AuthProvider):
    """Bokeh's authentication hook: a request is the operator's if it carries the token."""

    def __init__(self, token: str) -> None:
        self._token = token
        super().__init__()

    @property
    def get_user(self) -> Callable[[RequestHandler], str | None]:
        return self._user

    @property
    def login_url(self) -> str:
        return "/refused"

    @property
    def login_handler(self) -> type[RequestHandler]:
        return _Refused

    def _user(self, handler: RequestHandler) -> str | None:
        given = handler.get_argument("token", None)
        if token_matches(self._token, given):
            handler.set_cookie(COOKIE, given, httponly=True, samesite="Strict")
            return "operator"
        if token_matches(self._token, handler.get_cookie(COOKIE)):
            return "operator"
        return None


class ControlSeat:
    """The one controlling client: claimed, refreshed by heartbeats, released or lost."""

    def __init__(self, silence: float = DEFAULT_SILENCE,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not silence > 0:
            raise ValueError(f"silence = {silence!r} s must be positive")
        self.silence = silence
        self._clock = clock
        self._holder: str | None = None
        self._heard = 0.0
        self._lock = threading.Lock()

    @property
    def holder(self) -> str | None:
        return self._holder

    def claim(self, client: str) -> bool:
        """Take the seat if it is free (or lost to silence); True if ``client`` holds it."""
        with self._lock:
            if self._holder is not None and self._clock() - self._heard > self.silence:
                self._holder = None
            if self._holder is None:
                self._holder, self._heard = client, self._clock()
            return self._holder == client

    def heard(self, client: str) -> None:
        with self._lock:
            if self._holder == client:
                self._heard = self._clock()

    def release(self, client: str) -> None:
        with self._lock:
            if self._holder == client:
                self._holder = None

    def holds(self, client: str) -> bool:
        return self._holder == client

    def silent_for(self) -> float | None:
        """Seconds since the holder was last heard; None while nobody holds the seat."""
        with self._lock:
            return None if self._holder is None else self._clock() - self._heard
