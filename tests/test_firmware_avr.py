"""The sketch builds for the rig's board, the Arduino Mega 2560, with Debian's arduino-mk and
avr-gcc (installed by .ci/run), with no warning from the sketch's own files."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

SKETCH = Path(__file__).resolve().parents[1] / "firmware" / "ccpp_rig"
ARDUINO_MK = Path("/usr/share/arduino/Arduino.mk")


def test_the_sketch_compiles_for_the_atmega2560(tmp_path: Path) -> None:
    if shutil.which("avr-gcc") is None or not ARDUINO_MK.exists():
        pytest.skip("avr-gcc")
    result = subprocess.run(["make", "-C", str(SKETCH), f"OBJDIR={tmp_path}"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    hex_files = list(tmp_path.glob("*.hex"))
    assert len(hex_files) == 1 and hex_files[0].stat().st_size > 1000
    output = result.stdout + result.stderr
    own = [line for line in output.splitlines()
           if "warning" in line and re.search(r"ccpp_rig\.ino|rig_protocol\.[ch]|rig_limits", line)]
    assert own == []
    program = re.search(r"Program:\s+(\d+) bytes", output)
    assert program and int(program.group(1)) < 256 * 1024 - 8 * 1024   # flash less bootloader
