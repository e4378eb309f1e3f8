"""Sweep files, sampling and figures of merit against closed forms (no cluster needed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import parse_system
from ccpp_cosim.sweep import (SweepFileError, apply_values, evaluate, load_sweep, parse_figure,
                              parse_sweep)

ROOT = Path(__file__).resolve().parents[1]


def lag_system(stop: float = 1.0) -> dict:
    return {"system": {"name": "lag", "step": 1e-3, "stop_time": stop},
            "components": {
                "source": {"model": "ccpp_cosim.blocks:StepSource", "parameters": {"final": 1.0}},
                "lag": {"model": "ccpp_cosim.blocks:FirstOrderLag", "parameters": {"T": 0.1}}},
            "connections": [{"from": "source.y", "to": "lag.u"}]}


def sweep(parameters: dict, head: dict | None = None, **extra: object) -> dict:
    return {"sweep": {"name": "s", **(head or {})}, "parameters": parameters,
            "figures": {"y_end": {"signal": "lag.y", "kind": "final"}}, **extra}


SYSTEM = parse_system(lag_system())


def test_grid_is_the_full_factorial_with_linspace_and_geomspace_axes() -> None:
    spec = parse_sweep(sweep({"lag.K": [1.0, 2.0, 3.0],
                              "lag.T": {"start": 0.01, "stop": 1.0, "num": 3, "log": True},
                              "source.final": {"start": 0.0, "stop": 1.0, "num": 5}}),
                       system=SYSTEM)
    runs = spec.runs()
    assert len(runs) == 3 * 3 * 5
    assert spec.axes[1].values == pytest.approx((0.01, 0.1, 1.0))
    assert spec.axes[2].values == pytest.approx((0.0, 0.25, 0.5, 0.75, 1.0))
    combos = {(c.values["lag.K"], round(c.values["lag.T"], 12), c.values["source.final"])
              for c in runs}
    assert len(combos) == 45
    assert len({c.run_id for c in runs}) == 45


def test_run_ids_are_stable_and_depend_on_values_and_system_only() -> None:
    a = parse_sweep(sweep({"lag.K": [1.0, 2.0]}), system=SYSTEM).runs()
    b = parse_sweep(sweep({"lag.K": [2.0, 5.0]}), system=SYSTEM).runs()
    assert a[1].run_id == b[0].run_id  # K = 2 in both sweeps: the same run
    assert a[0].run_id != b[1].run_id
    other = parse_system({**lag_system(stop=2.0)})
    c = parse_sweep(sweep({"lag.K": [1.0, 2.0]}), system=other).runs()
    assert {r.run_id for r in c}.isdisjoint(r.run_id for r in a)
    d = parse_sweep(sweep({"lag.K": [1.0, 2.0]}, {"mode": "fmu"}), system=SYSTEM).runs()
    assert {r.run_id for r in d}.isdisjoint(r.run_id for r in a)
    reworded = parse_system({**lag_system(), "system": {**lag_system()["system"],
                                                          "description": "other words"}})
    e = parse_sweep(sweep({"lag.K": [1.0, 2.0]}), system=reworded).runs()
    assert [r.run_id for r in e] == [r.run_id for r in a]  # a description changes no result


def test_changed_model_code_gives_new_run_ids(tmp_path: Path) -> None:
    wrapper = tmp_path / "ccpp_test_lag_fmu.py"
    source = (ROOT / "tests" / "fmus" / "lag" / "ccpp_test_lag_fmu.py").read_text()
    wrapper.write_text(source, encoding="utf-8")
    data = lag_system()
    data["components"]["lag"] = {"fmu": str(wrapper), "parameters": {"T": 0.1}}

    def ids() -> list[str]:
        spec = parse_sweep(sweep({"lag.K": [1.0, 2.0]}), system=parse_system(data))
        return [case.run_id for case in spec.runs()]

    before = ids()
    assert ids() == before
    wrapper.write_text(source + "# edited\n", encoding="utf-8")
    assert set(ids()).isdisjoint(before)


@pytest.mark.parametrize("method", ["random", "lhs"])
def test_the_same_seed_gives_the_same_samples_and_another_seed_others(method: str) -> None:
    def samples(seed: int) -> list[dict]:
        spec = parse_sweep(sweep({"lag.K": {"distribution": "uniform", "low": 1.0, "high": 3.0},
                                  "lag.T": {"distribution": "loguniform", "low": 0.01,
                                            "high": 1.0}},
                                 {"method": method, "samples": 16, "seed": seed}), system=SYSTEM)
        return [case.values for case in spec.runs()]

    first, again, other = samples(7), samples(7), samples(8)
    assert first == again
    assert first != other
    k = np.array([v["lag.K"] for v in first])
    t = np.array([v["lag.T"] for v in first])
    assert np.all((k >= 1.0) & (k <= 3.0)) and np.all((t >= 0.01) & (t <= 1.0))


def test_latin_hypercube_puts_one_sample_in_every_stratum_of_every_parameter() -> None:
    n = 20
    spec = parse_sweep(sweep({"lag.K": {"distribution": "uniform", "low": 0.0, "high": 2.0},
                              "lag.T": {"distribution": "loguniform", "low": 0.01, "high": 1.0}},
                             {"method": "lhs", "samples": n, "seed": 3}), system=SYSTEM)
    values = [case.values for case in spec.runs()]
    k_bins = np.floor(np.array([v["lag.K"] for v in values]) / 2.0 * n).astype(int)
    t_bins = np.floor((np.log10([v["lag.T"] for v in values]) + 2) / 2 * n).astype(int)
    assert sorted(k_bins) == list(range(n))
    assert sorted(t_bins) == list(range(n))


def test_normal_samples_have_the_asked_mean_and_spread() -> None:
    n = 4000
    spec = parse_sweep(sweep({"lag.K": {"distribution": "normal", "mean": 2.0, "std": 0.5}},
                             {"method": "random", "samples": n, "seed": 11}), system=SYSTEM)
    k = np.array([case.values["lag.K"] for case in spec.runs()])
    assert abs(k.mean() - 2.0) < 4 * 0.5 / math.sqrt(n)
    assert k.std() == pytest.approx(0.5, rel=0.05)


def test_grid_points_each_run_every_sample_and_cases_are_one_more_axis() -> None:
    spec = parse_sweep(sweep({"lag.K": [1.0, 2.0],
                              "lag.T": {"distribution": "uniform", "low": 0.1, "high": 0.2}},
                             {"method": "random", "samples": 3, "seed": 1},
                             cases=[{"source.final": 1.0}, {"source.final": -1.0}]),
                       system=SYSTEM)
    runs = spec.runs()
    assert len(runs) == 2 * 2 * 3
    assert spec.parameters == ["lag.K", "lag.T", "source.final"]
    per_k = {k: sorted(c.values["lag.T"] for c in runs if c.values["lag.K"] == k)
             for k in (1.0, 2.0)}
    assert per_k[1.0] == per_k[2.0]


def test_apply_values_sets_parameters_start_values_and_system_settings() -> None:
    data = lag_system()
    data["components"]["lag"]["start"] = {"y0": 0.5}
    system = parse_system(data)
    changed = apply_values(system, {"lag.K": 3.0, "lag.y0": 0.25, "system.stop_time": 2.0})
    lag = changed.component("lag")
    assert lag.parameters == {"T": 0.1, "K": 3.0}
    assert lag.start == {"y0": 0.25}
    assert changed.stop_time == 2.0
    assert system.component("lag").parameters == {"T": 0.1}  # the original is untouched


@pytest.mark.parametrize("parameters, head, item", [
    ({"nolag.K": [1.0]}, {}, "parameters.nolag.K"),
    ({"lag": [1.0]}, {}, "parameters.lag"),
    ({"lag.K": []}, {}, "parameters.lag.K"),
    ({"lag.K": [1.0, 1.0]}, {}, "parameters.lag.K"),
    ({"lag.K": {"start": 1.0, "stop": 2.0}}, {}, "parameters.lag.K"),
    ({"lag.K": {"distribution": "uniform", "low": 1.0, "high": 2.0}}, {}, "sweep.method"),
    ({"lag.K": {"distribution": "uniform", "low": 1.0, "high": 2.0}},
     {"method": "lhs", "samples": 4}, "sweep.seed"),
    ({"lag.K": {"distribution": "uniform", "low": 2.0, "high": 1.0}},
     {"method": "lhs", "samples": 4, "seed": 1}, "parameters.lag.K.high"),
    ({"lag.K": {"distribution": "cauchy", "low": 1.0, "high": 2.0}},
     {"method": "lhs", "samples": 4, "seed": 1}, "parameters.lag.K.distribution"),
    ({"system.algorithm": ["jacobi"]}, {}, "parameters.system.algorithm"),
    ({"lag.K": [1.0]}, {"mode": "remote"}, "sweep.mode"),
])
def test_bad_sweep_files_name_the_item(parameters: dict, head: dict, item: str) -> None:
    with pytest.raises(SweepFileError) as error:
        parse_sweep(sweep(parameters, head), system=SYSTEM)
    assert error.value.item == item


def test_bad_figures_name_the_item_and_the_problem() -> None:
    data = sweep({"lag.K": [1.0]})
    data["figures"] = {"e": {"signal": "lag.y", "kind": "rms_error"}}
    with pytest.raises(SweepFileError, match="needs a 'reference'") as error:
        parse_sweep(data, system=SYSTEM)
    assert error.value.item == "figures.e"
    data["figures"] = {"e": {"signal": "lag.y", "kind": "median"}}
    with pytest.raises(SweepFileError, match="'median' is not one of"):
        parse_sweep(data, system=SYSTEM)


def test_sweep_file_resolves_a_built_in_system_and_its_overrides(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nsystem = "lag-chain"\nstop_time = 0.25\n'
                    '[parameters]\n"lag1.T" = [0.1, 0.2]\n'
                    '[figures]\ny = { signal = "lag3.y", kind = "final" }\n', encoding="utf-8")
    spec = load_sweep(path)
    assert spec.name == "s" and spec.system.name == "lag-chain"
    assert spec.system.stop_time == 0.25
    with pytest.raises(SweepFileError, match="syntax"):
        (tmp_path / "bad.toml").write_text("[sweep\n", encoding="utf-8")
        load_sweep(tmp_path / "bad.toml")


def test_example_sweeps_parse() -> None:
    examples = sorted((ROOT / "examples" / "sweeps").glob("*.toml"))
    assert examples
    for path in examples:
        assert load_sweep(path).runs()


# --- figures against closed forms ------------------------------------------------------------

def figure(kind: str, **options: object) -> object:
    return parse_figure(kind, {"signal": "a.y", "kind": kind, **options})


T, K = 0.2, 2.0
TIME = np.linspace(0.0, 4.0, 40001)
LAG = {"time": TIME, "a.y": K * (1 - np.exp(-TIME / T)), "a.r": np.full_like(TIME, K)}


def test_first_order_lag_settling_and_rise_times_are_t_ln_1_over_tol_and_t_ln_9() -> None:
    assert evaluate(figure("settling_time", target=K), LAG) == pytest.approx(T * math.log(50),
                                                                             rel=1e-6)
    assert evaluate(figure("settling_time", target=K, tolerance=0.05), LAG) == pytest.approx(
        T * math.log(20), rel=1e-6)
    assert evaluate(figure("rise_time", target=K), LAG) == pytest.approx(T * math.log(9),
                                                                         rel=1e-6)
    assert evaluate(figure("overshoot", target=K), LAG) == 0.0
    assert evaluate(figure("final"), LAG) == pytest.approx(K * (1 - math.exp(-20)))


def test_settling_time_is_counted_from_the_window_start_and_nan_if_never_settled() -> None:
    t0 = 1.0
    delayed = {"time": TIME, "a.y": np.where(TIME < t0, 0.0, K * (1 - np.exp(-(TIME - t0) / T)))}
    assert evaluate(figure("settling_time", target=K, **{"from": t0}), delayed) == pytest.approx(
        T * math.log(50), rel=1e-6)
    assert math.isnan(evaluate(figure("settling_time", target=2 * K), LAG))


def test_error_figures_against_a_constant_and_a_signal_match_the_integrals() -> None:
    tf = TIME[-1]
    # ∫ (K e^{-t/T})² dt = K² T/2 (1 - e^{-2 tf/T})
    ise = K ** 2 * T / 2 * (1 - math.exp(-2 * tf / T))
    assert evaluate(figure("ise", reference=K), LAG) == pytest.approx(ise, rel=1e-6)
    assert evaluate(figure("rms_error", reference="a.r"), LAG) == pytest.approx(
        math.sqrt(ise / tf), rel=1e-6)
    assert evaluate(figure("iae", reference=K), LAG) == pytest.approx(
        K * T * (1 - math.exp(-tf / T)), rel=1e-6)
    assert evaluate(figure("max_error", reference=K), LAG) == pytest.approx(K)


def test_overshoot_of_an_underdamped_second_order_step_is_exp_minus_zeta_pi() -> None:
    zeta, wn = 0.3, 10.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.linspace(0, 6, 60001)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                      * np.sin(wd * t))
    columns = {"time": t, "a.y": y}
    assert evaluate(figure("overshoot", target=1.0), columns) == pytest.approx(
        100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-5)
    assert evaluate(figure("time_of_max"), columns) == pytest.approx(math.pi / wd, abs=2e-4)


def test_mean_rms_and_spread_of_a_sine_over_whole_periods() -> None:
    t = np.linspace(0, 2.0, 2001)
    columns = {"time": t, "a.y": 1.5 + 3.0 * np.sin(2 * math.pi * 2.0 * t)}
    assert evaluate(figure("mean"), columns) == pytest.approx(1.5, abs=1e-9)
    assert evaluate(figure("std"), columns) == pytest.approx(3.0 / math.sqrt(2), rel=1e-5)
    assert evaluate(figure("rms"), columns) == pytest.approx(math.sqrt(1.5 ** 2 + 4.5), rel=1e-5)
    assert evaluate(figure("peak_to_peak"), columns) == pytest.approx(6.0, rel=1e-6)
    assert evaluate(figure("mean", **{"from": 0.5, "to": 0.625}), columns) == pytest.approx(
        1.5 + 3.0 * 2 / math.pi, rel=1e-5)  # a quarter period: from a zero to a crest


def test_a_figure_of_a_signal_not_recorded_names_it() -> None:
    with pytest.raises(KeyError, match="no signal 'a.z'"):
        evaluate(parse_figure("f", {"signal": "a.z", "kind": "max"}), LAG)


def test_event_values_are_swept_by_target_and_time() -> None:
    data = lag_system()
    data["events"] = [{"time": 0.5, "set": "source.final", "value": 2.0},
                      {"time": 0.2, "set": "lag.K", "value": 1.5}]
    system = parse_system(data)
    spec = parse_sweep(sweep({"source.final@0.5": [3.0, 4.0]}), system=system)
    changed = apply_values(system, spec.runs()[1].values)
    assert [(e.time, e.target, e.value) for e in changed.events] == [
        (0.2, ("lag", "K"), 1.5), (0.5, ("source", "final"), 4.0)]
    with pytest.raises(SweepFileError,
                       match=r"no event at 0.4 s \(events of source.final at 0.5 s"):
        parse_sweep(sweep({"source.final@0.4": [3.0]}), system=system)
    with pytest.raises(SweepFileError, match="no event sets lag.T"):
        parse_sweep(sweep({"lag.T@0.5": [3.0]}), system=system)
