"""The BLDC FMU: builds, validates, simulates, refuses bad input, and loads its kernels from cache."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from ccpp_cosim.bldc import DEFAULTS
from ccpp_cosim.numba_cache import CACHE_ROOT
from ccpp_cosim.build import FMU_SOURCES, build_fmu, fmu_source

from conftest import simulate


@pytest.fixture(scope="module")
def fmu(tmp_path_factory) -> Path:
    source = fmu_source(FMU_SOURCES / "bldc" / "ccpp_bldc_fmu.py")
    return build_fmu(source, tmp_path_factory.mktemp("bldc_fmu"))


def test_fmu_validates(fmu):
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_fmu_simulates_to_no_load_speed(fmu, mode):
    result = simulate(str(fmu), stop_time=0.25, output_interval=1e-3,
                          start_values={"v_ref": 5.0, "mode": mode},
                          output=["omega_m", "speed_rpm", "i_a"])
    expected = 0.5 * DEFAULTS.V_bus / DEFAULTS.ke
    tolerance = 1e-3 if mode != 2 else 1e-2  # first order: e^(-20*0.25) = 0.7 % left
    assert result["omega_m"][-1] == pytest.approx(expected, rel=tolerance)


def test_fmu_reports_bad_input_as_error_status(fmu):
    messages: list[str] = []

    def logger(component, instance, status, category, message):
        messages.append(message.decode())

    with pytest.raises(Exception):
        simulate(str(fmu), stop_time=0.01, output_interval=1e-3,
                     start_values={"v_ref": 12.0}, logger=logger, debug_logging=True)
    assert any("v_ref" in m and "12" in m for m in messages), messages


def test_fmu_refuses_bad_parameter_at_initialisation(fmu):
    messages: list[str] = []

    def logger(component, instance, status, category, message):
        messages.append(message.decode())

    with pytest.raises(Exception):
        simulate(str(fmu), stop_time=0.01, start_values={"R": -0.8}, logger=logger,
                     debug_logging=True)
    assert any("R = -0.8" in m for m in messages), messages


_CHILD = textwrap.dedent("""
    import json, sys
    from fmpy import simulate_fmu
    simulate_fmu(sys.argv[1], stop_time=0.002, output_interval=1e-3, start_values={"v_ref": 1.0})
    # the FMU's copy of the module (under the FMU's module namespace)
    # (the model's one compiled call per step, which has the mode's kernel compiled into it)
    module = next(m for name, m in sys.modules.items() if name.endswith("ccpp_cosim.bldc.step"))
    stats = module.bldc_step.stats
    print(json.dumps({"hits": sum(stats.cache_hits.values()),
                      "misses": sum(stats.cache_misses.values()),
                      "cache": stats.cache_path,
                      "file": module.__file__}))
""")


def _load_in_new_process(fmu: Path) -> dict:
    done = subprocess.run([sys.executable, "-c", _CHILD, str(fmu)], capture_output=True,
                          text=True, timeout=300, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_second_load_in_a_new_process_does_not_recompile(fmu):
    _load_in_new_process(fmu)  # fills the cache if nothing else did
    second = _load_in_new_process(fmu)
    assert second["misses"] == 0 and second["hits"] >= 1, second
    assert Path(second["cache"]).is_relative_to(CACHE_ROOT)
