"""Tuning: Ziegler–Nichols rules and the relay auto-tune against plants with known answers."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from scipy.optimize import brentq

from ccpp_cosim.controller.tuning import relay_autotune, relay_tune, ziegler_nichols
from ccpp_cosim.model import ModelError


class Fopdt:
    """K e^(−Ls)/(Ts + 1), ZOH-exact, delay a whole number of steps."""

    def __init__(self, K: float, T: float, L: float, dt: float) -> None:
        self.K, self.T, self.y = K, T, 0.0
        self.buffer = deque([0.0] * int(round(L / dt)))

    def __call__(self, u: float, dt: float) -> float:
        self.buffer.append(u)
        delayed = self.buffer.popleft()
        self.y = self.K * delayed + (self.y - self.K * delayed) * math.exp(-dt / self.T)
        return self.y


class ThirdOrderLag:
    """K/(Ts + 1)³ as three ZOH lags in series."""

    def __init__(self, K: float, T: float) -> None:
        self.gains, self.T, self.x = (K, 1.0, 1.0), T, [0.0, 0.0, 0.0]

    def __call__(self, u: float, dt: float) -> float:
        a = math.exp(-dt / self.T)
        for i, g in enumerate(self.gains):
            self.x[i] = g * u + (self.x[i] - g * u) * a
            u = self.x[i]
        return u


def test_ziegler_nichols_classic_rule():
    ku, tu = 4.0, 2.0
    p, pi, pid = (ziegler_nichols(ku, tu, kind) for kind in ("P", "PI", "PID"))
    assert (p.kp, p.ki, p.kd) == (2.0, 0.0, 0.0)
    assert pi.kp == pytest.approx(1.8) and pi.ki == pytest.approx(1.8 / (tu / 1.2))
    assert pid.kp == pytest.approx(2.4)
    assert pid.ki == pytest.approx(2.4 / (tu / 2)) and pid.kd == pytest.approx(2.4 * tu / 8)


def test_thesis_table_4_1_is_the_same_rule_with_time_constants_in_its_gain_columns():
    # Thesis Table 4.1: Kp = Pu/2, Pu/2.2, Pu/1.7; "Ki" = Tu/1.2, Tu/2; "Kd" = Tu/8.
    ku, tu = 10.0, 3.0
    for kind, divisor in (("P", 2.0), ("PI", 2.2), ("PID", 1.7)):
        assert ziegler_nichols(ku, tu, kind).kp == pytest.approx(ku / divisor, rel=0.02)
    pid = ziegler_nichols(ku, tu, "PID")
    assert pid.kp / pid.ki == pytest.approx(tu / 2)   # Ti, the table's "Ki" column
    assert pid.kd / pid.kp == pytest.approx(tu / 8)   # Td, the table's "Kd" column


def test_relay_on_fopdt_matches_the_exact_limit_cycle():
    # Ideal relay ±d on K e^(−Ls)/(Ts+1) (Åström & Hägglund): a = K d (1 − e^(−L/T)),
    # period = 2L + 2T ln(2 − e^(−L/T)), derived from the exponential arcs between switches.
    K, T, L, d, dt = 2.0, 1.0, 0.3, 1.0, 1e-3
    result = relay_autotune(Fopdt(K, T, L, dt), y0=0.0, setpoint=0.0, bias=0.0,
                            relay_amplitude=d, dt=dt, duration=20.0)
    assert result.amplitude == pytest.approx(K * d * (1 - math.exp(-L / T)), rel=0.01)
    assert result.tu == pytest.approx(2 * L + 2 * T * math.log(2 - math.exp(-L / T)), rel=0.01)


def test_relay_on_third_order_lag_finds_ultimate_gain_and_period():
    # K/(Ts+1)³: phase −180° at ω = √3/T, |G| = K/8 → Ku = 8/K, Tu = 2πT/√3. The describing
    # function is an approximation (harmonics); the exact relay period follows Tsypkin's locus.
    K, T, dt = 2.0, 1.0, 1e-3
    result = relay_autotune(ThirdOrderLag(K, T), y0=0.0, setpoint=0.0, bias=0.0,
                            relay_amplitude=1.0, dt=dt, duration=40.0)
    assert result.ku == pytest.approx(8 / K, rel=0.05)
    assert result.tu == pytest.approx(2 * math.pi * T / math.sqrt(3), rel=0.05)

    def g(w):
        return K / (1 + 1j * w * T) ** 3

    harmonics = np.arange(1, 4001, 2)
    w_relay = brentq(lambda w: float(np.sum(g(harmonics * w).imag / harmonics)), 0.5, 3.0)
    assert result.tu == pytest.approx(2 * math.pi / w_relay, rel=0.005)


def test_relay_tune_gains_stabilise_the_plant_it_was_run_on():
    K, T, dt = 1.0, 0.5, 1e-3
    gains, result = relay_tune(ThirdOrderLag(K, T), "PI", y0=0.0, setpoint=0.0, bias=0.0,
                               relay_amplitude=1.0, dt=dt, duration=20.0)
    assert gains.kp == pytest.approx(0.45 * result.ku)
    # Ziegler–Nichols PI leaves the loop stable: the closed loop's poles lie in the left half.
    kp, ki = gains.kp, gains.ki
    # 1 + C G = 0 with C = kp + ki/s, G = K/(Ts+1)^3 → s (Ts+1)^3 + K (kp s + ki) = 0
    poly = np.polymul([1, 0], np.polynomial.polynomial.polypow([1, T], 3)[::-1])
    poly = np.polyadd(poly, [K * kp, K * ki])
    assert np.all(np.roots(poly).real < 0)


def test_relay_with_hysteresis_and_bad_arguments():
    with pytest.raises(ModelError, match="relay_amplitude"):
        relay_autotune(Fopdt(1, 1, 0.1, 1e-3), y0=0, setpoint=0, bias=0, relay_amplitude=0.0,
                       dt=1e-3, duration=1.0)
    with pytest.raises(ModelError, match="cycles"):
        relay_autotune(Fopdt(1, 1, 0.1, 1e-3), y0=0, setpoint=0, bias=0, relay_amplitude=1.0,
                       dt=1e-3, duration=0.5)
    with pytest.raises(ModelError, match="tu"):
        ziegler_nichols(1.0, 0.0)
    with pytest.raises(ModelError, match="kind"):
        ziegler_nichols(1.0, 1.0, "PD")
