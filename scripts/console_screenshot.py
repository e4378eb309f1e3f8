"""docs/figures/console.png: the operator's console on the default system, in a headless Chromium.

The panel is driven as an operator would: armed, 450 rpm asked on the page, then the collective
bar to 15° and cyclic 1 to 8°; the picture is taken once the actuators have arrived.

    python scripts/console_screenshot.py [--out docs/figures/console.png]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from ccpp_cosim.cli import parser
from ccpp_cosim.cli.console import open_console
from ccpp_cosim.console.browser import HeadlessPanel, chromium_available
from ccpp_cosim.console.commands import checked

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    options = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    options.add_argument("--out", type=Path, default=REPO / "docs" / "figures" / "console.png")
    args = options.parse_args()
    if (missing := chromium_available()) is not None:
        print(f"console_screenshot: no headless browser: {missing}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as scratch:
        console = parser().parse_args(["console", "--mode", "in-process", "--port", "0",
                                       "--out", str(Path(scratch) / "run"), "--silence", "10"])
        session, server = open_console(console)
        panel = HeadlessPanel(server.url, width=1300, height=1130)
        session.start()  # with the page already open: the run starts on the picture
        try:
            client = panel.wait_for(lambda: session.seat.holder, 30, "the page")
            panel.click("arm")
            panel.type_into("rpm", "450")
            panel.wait_for(lambda: session.state.setpoint_rpm == 450.0, 60, "the setpoint")
            for setting, deg in (("collective", 15.0), ("cyclic1", 8.0)):
                session.submit(checked("setting", {"name": setting, "deg": deg}, client))
            target = session.t + 2.5
            panel.wait_for(lambda: session.t >= target, 300, "2.5 s of the run")
            time.sleep(0.5)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            panel.screenshot(str(args.out))
        finally:
            panel.close()
            session.stop()
            session.join(60)
            server.shutdown()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
