"""Discrete PID: closed-form responses on first-order plants, anti-windup bounds, bumpless
transfer, reset and bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.controller.pid import AntiWindup, DiscretePid, PidGains, PidSettings
from ccpp_cosim.model import ModelError


class ZohLag:
    """K/(T s + 1) driven through a zero-order hold: y_{k+1} = a y_k + K (1 − a) u_k, exact."""

    def __init__(self, gain: float, time_constant: float, h: float, y0: float = 0.0) -> None:
        self.gain, self.a, self.y = gain, math.exp(-h / time_constant), y0

    def __call__(self, u: float) -> float:
        self.y = self.a * self.y + self.gain * (1 - self.a) * u
        return self.y


def run_loop(pid: DiscretePid, plant: ZohLag, setpoints: np.ndarray) -> tuple[np.ndarray, ...]:
    """u_k = PID(r_k, y_k) then y_{k+1} = plant(u_k); returns y_k, u_k, I after sample k."""
    ys, us, integrals = [], [], []
    y = plant.y
    for r in setpoints:
        u = pid.update(float(r), y)
        ys.append(y), us.append(u), integrals.append(pid.integral)
        y = plant(u)
    return np.array(ys), np.array(us), np.array(integrals)


def settings(kp: float, ki: float = 0.0, kd: float = 0.0, h: float = 1e-3, **kw) -> PidSettings:
    kw.setdefault("u_min", -1e9)
    kw.setdefault("u_max", 1e9)
    return PidSettings(PidGains(kp, ki, kd), h, **kw)


def test_p_control_matches_the_sampled_closed_form():
    # y_k = y_inf (1 − λ^k), λ = a − K(1 − a)Kp, y_inf = K Kp r / (1 + K Kp): a geometric series.
    K, T, h, kp, r = 2.0, 0.5, 0.01, 3.0, 1.5
    pid = DiscretePid(settings(kp, h=h))
    ys, _, _ = run_loop(pid, ZohLag(K, T, h), np.full(300, r))
    a = math.exp(-h / T)
    lam = a - K * (1 - a) * kp
    k = np.arange(300)
    expected = K * kp * r / (1 + K * kp) * (1 - lam**k)
    assert np.max(np.abs(ys - expected)) < 1e-12


def test_pi_step_on_a_first_order_plant_matches_the_continuous_closed_form():
    # Ki = Kp/T cancels the plant pole: Y/R = 1/(τc s + 1), τc = T/(K Kp), and
    # U = R (T s + 1)/(K (τc s + 1)) → u(t) = (r/K) [1 + (T/τc − 1) e^(−t/τc)].
    K, T, kp, r = 2.0, 0.4, 4.0, 1.0
    tau_c = T / (K * kp)
    h = tau_c / 1000
    pid = DiscretePid(settings(kp, kp / T, h=h))
    n = int(6 * tau_c / h)
    ys, us, _ = run_loop(pid, ZohLag(K, T, h), np.full(n, r))
    t = np.arange(n) * h
    y_exact = r * (1 - np.exp(-t / tau_c))
    u_exact = r / K * (1 + (T / tau_c - 1) * np.exp(-t / tau_c))
    # The loop's extra half-sample of delay costs O(h/τc) = 0.1 %.
    assert np.max(np.abs(ys - y_exact)) < 3e-3 * r
    assert np.max(np.abs(us[1:] - u_exact[1:])) < 3e-3 * np.max(u_exact)
    assert us[0] == pytest.approx(kp * r)
    assert ys[-1] == pytest.approx(r, abs=3e-3)


def test_derivative_on_measurement_is_a_first_order_filtered_slope():
    # y = s·t, r constant, c = 0: D → −Kd s (1 − e^(−t/Tf)); backward Euler with Tf/h = 100.
    kd, tf, h, slope = 0.3, 0.05, 5e-4, 2.0
    pid = DiscretePid(settings(0.0, 0.0, kd, h=h, t_filter=tf))
    n = 2000
    d = []
    for k in range(n):
        pid.update(1.0, slope * k * h)
        d.append(pid.derivative)
    t = np.arange(n) * h  # the first derivative sample (k = 1) has seen one interval
    expected = -kd * slope * (1 - np.exp(-t / tf))
    assert np.max(np.abs(np.array(d) - expected)) < 0.01 * kd * slope
    assert d[-1] == pytest.approx(-kd * slope, rel=1e-4)


@pytest.mark.parametrize("b, c", [(1.0, 0.0), (0.5, 0.0), (0.0, 1.0)])
def test_setpoint_weights_set_the_kick_of_a_setpoint_step(b, c):
    kp, kd, tf, h, step = 2.0, 0.1, 0.01, 1e-3, 0.5
    pid = DiscretePid(settings(kp, 0.0, kd, h=h, b=b, c=c, t_filter=tf))
    u0 = pid.update(0.0, 0.0)
    u1 = pid.update(step, 0.0)
    assert u1 - u0 == pytest.approx(kp * b * step + c * kd / (tf + h) * step, rel=1e-12)


@pytest.mark.parametrize("b, c", [(0.4, 0.3), (0.0, 0.7), (1.0, 1.0)])
def test_weights_act_on_p_and_d_only_the_integral_sees_the_true_error_open_loop(b, c):
    # Fixed r, measurement ramp y_k = y0 + s h k, no saturation: the sums in closed form,
    #   P_k = Kp (b r − y_k),   I_k = Ki h Σ_{j<k} (r − y_j),
    #   D_k = a D_{k−1} − (Kd/(Tf + h)) s h, D_0 = 0  →  D_k = −(Kd/(Tf + h)) s h (1 − a^k)/(1 − a).
    kp, ki, kd, tf, h, r, y0, slope = 1.5, 40.0, 0.02, 4e-3, 1e-3, 2.0, 0.3, 5.0
    pid = DiscretePid(settings(kp, ki, kd, h=h, b=b, c=c, t_filter=tf, anti_windup=AntiWindup.NONE))
    k = np.arange(400)
    y = y0 + slope * h * k
    u = np.array([pid.update(r, float(y_k)) for y_k in y])
    a = tf / (tf + h)
    integral = ki * h * np.concatenate(([0.0], np.cumsum(r - y)[:-1]))
    derivative = -kd / (tf + h) * slope * h * (1 - a**k) / (1 - a)
    expected = kp * (b * r - y) + integral + derivative
    assert np.max(np.abs(u - expected)) < 1e-11 * np.max(np.abs(expected))


@pytest.mark.parametrize("b, c", [(0.3, 0.5), (0.0, 0.0)])
def test_with_setpoint_weights_below_one_the_loop_still_settles_on_the_setpoint(b, c):
    # Integral action on e = r − y removes the offset whatever b: y → r and u → r/K, so
    # I → r/K − Kp (b − 1) r. An integral on b·r − y would settle at y = b·r instead.
    K, T, h, kp, ki, r = 2.0, 0.2, 1e-3, 1.0, 15.0, 1.5
    pid = DiscretePid(settings(kp, ki, 0.01, h=h, b=b, c=c, t_filter=0.01))
    ys, us, integrals = run_loop(pid, ZohLag(K, T, h), np.full(8000, r))
    assert ys[-1] == pytest.approx(r, rel=1e-6)
    assert us[-1] == pytest.approx(r / K, rel=1e-6)
    assert integrals[-1] == pytest.approx(r / K - kp * (b - 1.0) * r, rel=1e-6)


def windup_run(scheme: AntiWindup, t_track: float = 0.05):
    # Unreachable setpoint: u saturates at 1, y → K·1 = 1 < r = 2, e → 1.
    h = 1e-3
    s = settings(1.0, 10.0, h=h, u_min=0.0, u_max=1.0, anti_windup=scheme, t_track=t_track)
    pid = DiscretePid(s)
    ys, us, integrals = run_loop(pid, ZohLag(1.0, 0.1, h), np.full(5000, 2.0))
    return pid, ys, us, integrals


def test_back_calculation_bounds_the_integral_at_its_closed_form():
    t_track = 0.05
    pid, ys, us, integrals = windup_run(AntiWindup.BACK_CALCULATION, t_track)
    error = 2.0 - ys[-1]
    h, ki = 1e-3, 10.0
    # Fixed point of I += Ki h e + (1 − e^(−h/Tt)) (u − v):  v − u = Ki h e / (1 − e^(−h/Tt)).
    expected_excess = ki * h * error / (1 - math.exp(-h / t_track))
    assert pid.unsaturated - 1.0 == pytest.approx(expected_excess, rel=1e-6)
    assert expected_excess == pytest.approx(ki * t_track * error, rel=0.02)  # ≈ Ki·Tt·e
    assert np.all(us <= 1.0)
    assert np.max(integrals) < 1.0 + 1.01 * ki * t_track * 2.0


def test_clamping_freezes_the_integral_once_saturated():
    pid, ys, us, integrals = windup_run(AntiWindup.CLAMPING)
    # Integration stops as soon as v exceeds u_max: v − u_max ≤ one increment Ki h e.
    assert pid.unsaturated - 1.0 <= 10.0 * 1e-3 * 2.0
    assert np.ptp(integrals[-1000:]) == 0.0


def test_without_anti_windup_the_integral_grows_without_bound():
    # The contrast that shows the two bounds above are the schemes' doing: I ≈ Ki ∫ e dt.
    pid, ys, us, integrals = windup_run(AntiWindup.NONE)
    error_integral = np.sum(2.0 - ys) * 1e-3
    assert integrals[-1] == pytest.approx(10.0 * error_integral, rel=1e-9)
    assert integrals[-1] > 40.0


def test_anti_windup_limits_overshoot_after_saturation():
    # Setpoint 2 (unreachable) for 2 s, then 0.5: the wound-up integral must unwind first.
    h = 1e-3
    r = np.concatenate([np.full(2000, 2.0), np.full(6000, 0.5)])
    delay = {}
    for scheme in AntiWindup:
        s = settings(1.0, 10.0, h=h, u_min=0.0, u_max=1.0, anti_windup=scheme, t_track=0.05)
        ys, _, _ = run_loop(DiscretePid(s), ZohLag(1.0, 0.1, h), r)
        delay[scheme] = np.argmax(ys[2000:] < 0.6) * h  # time to come down near 0.5
    # Without anti-windup the integral holds I ≈ Ki·(r − y)·2 s = 20 and u stays saturated until
    # it unwinds at Ki·0.5 per second: about 4 s. With either scheme the lag (0.1 s) dominates.
    assert delay[AntiWindup.NONE] > 3.0
    assert delay[AntiWindup.BACK_CALCULATION] < 0.3
    assert delay[AntiWindup.CLAMPING] < 0.3


def test_manual_to_auto_transfer_has_no_output_jump():
    h, u_manual = 1e-3, 0.3
    s = settings(2.0, 5.0, 0.01, h=h, u_min=0.0, u_max=1.0, t_filter=0.01)
    pid = DiscretePid(s)
    plant = ZohLag(1.0, 0.05, h)
    y = plant.y
    for _ in range(2000):  # manual until the plant has settled at K·u_manual
        u = pid.update(0.7, y, manual=True, manual_output=u_manual)
        y = plant(u)
    assert u == u_manual
    u_auto = pid.update(0.7, y)
    assert abs(u_auto - u_manual) < 1e-9
    # A transfer that forgets the integral would jump by Kp b e + I_lost; it is far from bumpless.
    naive = 2.0 * (0.7 - y)
    assert abs(naive - u_manual) > 0.1


def test_manual_to_auto_on_a_moving_plant_changes_only_by_the_proportional_action():
    h = 1e-3
    s = settings(2.0, 5.0, h=h, u_min=0.0, u_max=1.0)
    pid = DiscretePid(s)
    pid.update(0.7, 0.10, manual=True, manual_output=0.3)
    u_auto = pid.update(0.7, 0.12)
    assert u_auto - 0.3 == pytest.approx(-2.0 * 0.02, rel=1e-9)


def test_reset_clears_the_history():
    pid = DiscretePid(settings(2.0, 5.0, 0.1, h=1e-3, u_min=0.0, u_max=10.0, t_filter=0.01))
    for k in range(100):
        pid.update(5.0, 1.0 + 0.01 * k)
    pid.reset()
    assert pid.update(3.0, 1.0) == pytest.approx(2.0 * (3.0 - 1.0))  # P alone: no I, no D
    pid.reset(integral=1.5)
    assert pid.update(3.0, 1.0) == pytest.approx(2.0 * 2.0 + 1.5)


@pytest.mark.parametrize("field, value, name", [
    ("sample_time", 0.0, "sample_time"), ("sample_time", -1e-3, "sample_time"),
    ("sample_time", math.nan, "sample_time"), ("u_min", 10.0, "u_min"),
    ("b", 1.5, "b"), ("t_track", 0.0, "t_track"), ("t_filter", -1.0, "t_filter"),
])
def test_bad_settings_raise_model_error(field, value, name):
    kw = dict(gains=PidGains(1.0, 1.0), sample_time=1e-3, u_min=0.0, u_max=5.0, name="speed_")
    kw[field] = value
    with pytest.raises(ModelError, match=f"speed_{name}"):
        DiscretePid(PidSettings(**kw))


def test_negative_gain_and_nan_measurement_raise_model_error():
    with pytest.raises(ModelError, match="speed_kp"):
        DiscretePid(PidSettings(PidGains(-1.0), 1e-3, 0.0, 1.0, name="speed_"))
    pid = DiscretePid(PidSettings(PidGains(1.0), 1e-3, 0.0, 1.0, name="speed_"))
    with pytest.raises(ModelError, match="measurement = nan"):
        pid.update(1.0, math.nan)
