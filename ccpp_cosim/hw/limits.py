"""The rig's limits from their one source, ``limits.json``: ranges of the values on the wire and
the interlock constants, for the host, the emulator, the firmware and the spec alike.

``python -m ccpp_cosim.hw.limits`` regenerates what is derived from the file: the firmware header
``firmware/ccpp_rig/rig_limits.h`` and the limits table in ``PROTOCOL.md`` (between its
``limits`` markers). ``tests/test_rig_limits.py`` checks that both are up to date.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

LIMITS_FILE = Path(__file__).with_name("limits.json")
SPEC_FILE = Path(__file__).with_name("PROTOCOL.md")
HEADER_FILE = Path(__file__).resolve().parents[2] / "firmware" / "ccpp_rig" / "rig_limits.h"
TABLE_BEGIN = "<!-- limits: generated from limits.json by python -m ccpp_cosim.hw.limits -->"
TABLE_END = "<!-- limits: end -->"


@dataclass(frozen=True)
class Limit:
    """An inclusive range [min, max] of a wire value, in its wire unit."""

    name: str
    min: int
    max: int
    unit: str
    what: str

    def contains(self, value: int) -> bool:
        return self.min <= value <= self.max

    def problem(self, value: int, label: str | None = None) -> str | None:
        """None if ``value`` is in range, else a message naming the field, value and range."""
        if self.contains(value):
            return None
        return (f"{label or self.name} = {value} outside {self.min}..{self.max} {self.unit}")


@dataclass(frozen=True)
class Constant:
    name: str
    value: int
    unit: str
    what: str


def _load() -> tuple[dict[str, Limit], dict[str, Constant]]:
    data = json.loads(LIMITS_FILE.read_text(encoding="utf-8"))
    limits = {item["name"]: Limit(**item) for item in data["limits"]}
    constants = {item["name"]: Constant(**item) for item in data["constants"]}
    return limits, constants


LIMITS, CONSTANTS = _load()
V_REF_MV = LIMITS["v_ref_mv"]
PULSE_RATE_MPPS = LIMITS["pulse_rate_mpps"]
DT_US = LIMITS["dt_us"]
WATCHDOG_MS = LIMITS["watchdog_ms"]
PAYLOAD_BYTES = LIMITS["payload_bytes"]
HALL_CENTI_RPM = LIMITS["hall_centi_rpm"]
V_POT_MV = LIMITS["v_pot_mv"]
STALL_V_REF_MV = CONSTANTS["stall_v_ref_mv"].value
STALL_GRACE_S = CONSTANTS["stall_grace_ms"].value * 1e-3
STALL_EDGE_S = CONSTANTS["stall_edge_ms"].value * 1e-3
HALL_EDGES_PER_REV = CONSTANTS["hall_edges_per_rev"].value


# ---------------------------------------------------------------- generated text

def header_text() -> str:
    lines = ["/* Generated from ccpp_cosim/hw/limits.json by python -m ccpp_cosim.hw.limits:",
             " * do not edit. The rig's limits (PROTOCOL.md, limits table). */",
             "#ifndef RIG_LIMITS_H", "#define RIG_LIMITS_H", ""]
    for limit in LIMITS.values():
        suffix = "L" if limit.min < 0 else "UL"
        key = limit.name.upper()
        lines.append(f"/* {limit.what} [{limit.unit}] */")
        lines.append(f"#define RIG_{key}_MIN ({limit.min}{suffix})")
        lines.append(f"#define RIG_{key}_MAX ({limit.max}{suffix})")
    for constant in CONSTANTS.values():
        lines.append(f"/* {constant.what} [{constant.unit}] */")
        lines.append(f"#define RIG_{constant.name.upper()} ({constant.value}UL)")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def spec_table() -> str:
    rows = [TABLE_BEGIN, "", "| value | min | max | unit | what |", "| --- | --- | --- | --- | --- |"]
    rows += [f"| `{x.name}` | {x.min} | {x.max} | {x.unit} | {x.what} |" for x in LIMITS.values()]
    rows += ["", "| constant | value | unit | what |", "| --- | --- | --- | --- |"]
    rows += [f"| `{c.name}` | {c.value} | {c.unit} | {c.what} |" for c in CONSTANTS.values()]
    rows += ["", TABLE_END]
    return "\n".join(rows)


def spec_with_table(spec: str) -> str:
    """``spec`` with the text between the markers replaced by :func:`spec_table`."""
    begin, end = spec.index(TABLE_BEGIN), spec.index(TABLE_END) + len(TABLE_END)
    return spec[:begin] + spec_table() + spec[end:]


def write() -> list[Path]:
    HEADER_FILE.write_text(header_text(), encoding="utf-8")
    SPEC_FILE.write_text(spec_with_table(SPEC_FILE.read_text(encoding="utf-8")), encoding="utf-8")
    return [HEADER_FILE, SPEC_FILE]


if __name__ == "__main__":
    for path in write():
        print(path)
