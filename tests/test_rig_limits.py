"""One table of limits: the spec's table and the firmware header are generated from limits.json
and up to date; the host's codec and the C code take their values from it."""

from __future__ import annotations

import re

from ccpp_cosim.hw import limits
from ccpp_cosim.hw.protocol import DT_MAX, MAX_FRAME, PULSE_RATE_MAX, V_REF_MAX


def test_the_firmware_header_is_generated_from_the_table() -> None:
    assert limits.HEADER_FILE.read_text(encoding="utf-8") == limits.header_text(), (
        "run python -m ccpp_cosim.hw.limits")


def test_the_spec_carries_the_table() -> None:
    spec = limits.SPEC_FILE.read_text(encoding="utf-8")
    assert limits.spec_with_table(spec) == spec, "run python -m ccpp_cosim.hw.limits"
    for limit in limits.LIMITS.values():
        assert f"| `{limit.name}` | {limit.min} | {limit.max} |" in spec


def test_the_header_defines_what_the_firmware_uses() -> None:
    header = limits.HEADER_FILE.read_text(encoding="utf-8")
    used = set()
    for path in (limits.HEADER_FILE.parent).glob("*.[ch]*"):
        used |= set(re.findall(r"\bRIG_[A-Z_]+_(?:MIN|MAX)\b|\bRIG_STALL_[A-Z_]+\b",
                               path.read_text(encoding="utf-8")))
    defined = set(re.findall(r"#define (RIG_\w+)", header))
    assert used <= defined | {"RIG_F_HALL_STALL"}


def test_the_codec_takes_its_ranges_from_the_table() -> None:
    # the physical meaning of the table's rows (10 V reference, the firmware's 10 kHz step
    # timer, a 1 s step at most, a 250-byte frame)
    assert V_REF_MAX == 10.0
    assert PULSE_RATE_MAX == 10_000.0
    assert DT_MAX == 1.0
    assert MAX_FRAME == 250


def test_a_limit_names_the_field_value_and_range() -> None:
    assert limits.DT_US.problem(0) == "dt_us = 0 outside 1..1000000 us"
    assert limits.DT_US.problem(1) is None
