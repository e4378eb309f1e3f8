"""Switching model: three star-connected phases behind a six-step bridge (compiled kernel).

State: phase currents i_a, i_b, i_c [A], speed ω [rad/s], angle θm [rad], the amplifier's
integrator, energy accumulators. Equations (paper §3.2):

    v_n = Σ_C (u_k − e_k − R i_k) / |C|     star point, eq. 20 over the conducting phases C
    L di_k/dt = u_k − v_n − e_k − R i_k      k in C (eq. 21); di_k/dt = 0 for a floating phase
    T_e = (kt/2) Σ f_k(θe) i_k               eq. 22 as Σ e_k i_k / ω with the ω cancelled
    J dω/dt = T_e − T_load − T_friction      eq. 23

Bridge legs (terminal voltage u_k against the − rail): a leg switched to + carries the duty-averaged
PWM voltage d·V_bus (synchronous rectification, so in either current direction); a leg switched to
− is at 0; an open leg conducts through a freewheel diode while its current flows (0 V for
i > 0 via the lower diode, V_bus for i < 0 via the upper one), and floats at v_n + e_k with zero
current once the current has reached zero, until that voltage leaves [0, V_bus] and a diode turns
on. The PWM carrier itself is averaged: the model resolves the commutation, not the chopping.

Integration: RK4 with the bridge topology frozen over each substep; substeps end exactly on Hall
edges (predicted from the speed) so commutation happens on time, are at most ``dt_internal`` and
at most 1/40 of the commutation interval at the present speed; a substep in which a freewheeling
current is predicted to reach zero ends just past that instant, and the current, which has then
changed sign by a second-order amount, is set to zero; a substep in which Coulomb friction would
bring the shaft to rest ends there, and static friction holds it if it can.
"""

from __future__ import annotations

import math

import numpy as np

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.amplifier import amplifier_duty
from ccpp_cosim.bldc.commutation import (SECTOR_WIDTH, emf_shapes, hall_sector, hall_states,
                                         phase_pattern, time_to_edge, wrap_angle)
from ccpp_cosim.bldc.hall import hall_speed, record_edge
from ccpp_cosim.bldc.layout import (
    N_INTEGRATED, P_H, P_KE, P_KT, P_L, P_LOCK, P_PP, P_R, P_VBUS, U_DIR, U_ENABLE, U_TLOAD,
    U_VREF, X_IA, X_INT, X_OMEGA, X_THETA, X_TIME, Y_DUTY,
    Y_EA, Y_HA, Y_HALL_SPEED, Y_IA, Y_IDC, Y_PELEC, Y_TE, Y_THETA_E, Y_VA, Y_VN)
from ccpp_cosim.bldc.mechanics import acceleration, stick, time_to_stop
from ccpp_cosim.bldc.parameters import STEPS_PER_COMMUTATION

_MIN_STEP = 1e-12
#: Substep budget of one call (see :func:`advance_switching`): Hall edges, diode turn-offs and
#: the speed rule add substeps to the dt/dt_internal of a quiet step; at the top speed of
#: 953 rpm the rule alone asks for about 1 per 44 us.
MAX_SUBSTEP_FACTOR = 20
MAX_EXTRA_SUBSTEPS = 10_000


@kernel
def _measured_current(ia: float, ib: float, ic: float, pattern) -> float:
    """The amplifier's current measurement [A]: half the driven pair's current difference,
    positive when motoring in the commanded sense."""
    return 0.5 * (pattern[0] * ia + pattern[1] * ib + pattern[2] * ic)


@kernel
def _back_emfs(theta_m: float, omega: float, p) -> tuple[float, float, float]:
    fa, fb, fc = emf_shapes(p[P_PP] * theta_m)
    half_e = 0.5 * p[P_KE] * omega
    return half_e * fa, half_e * fb, half_e * fc


@kernel
def _rates(ia: float, ib: float, ic: float, omega: float, theta: float, x_int: float, p, u,
           pattern, topology):
    """Right-hand side for a frozen bridge topology at phase currents [A], speed [rad/s], angle
    [rad] and amplifier integrator [1].

    ``pattern`` = switch states (s_a, s_b, s_c); ``topology`` = (conducting a, b, c [0/1],
    PWM leg a, b, c [0/1], fixed terminal voltage a, b, c [V]).
    Returns ((di_a, di_b, di_c, dω, dθ, dx_int, P_elec, P_copper, P_load, P_friction),
    (T_e, P_elec, v_n, duty, e_a, e_b, e_c))."""
    r = p[P_R]
    v_bus = p[P_VBUS]
    inv_l = 1.0 / p[P_L]
    fa, fb, fc = emf_shapes(p[P_PP] * theta)
    half_e = 0.5 * p[P_KE] * omega
    ea = half_e * fa
    eb = half_e * fb
    ec = half_e * fc
    if u[U_ENABLE] != 0.0:
        duty, int_rate = amplifier_duty(x_int, _measured_current(ia, ib, ic, pattern),
                                        u[U_VREF], p)
    else:
        duty = 0.0
        int_rate = 0.0
    ca, cb, cc, ma, mb, mc, fxa, fxb, fxc = topology
    ua = duty * v_bus if ma != 0.0 else fxa
    ub = duty * v_bus if mb != 0.0 else fxb
    uc = duty * v_bus if mc != 0.0 else fxc
    n = ca + cb + cc
    if n >= 2.0:
        v_n = (ca * (ua - ea - r * ia) + cb * (ub - eb - r * ib) + cc * (uc - ec - r * ic)) / n
        dia = ca * (ua - v_n - ea - r * ia) * inv_l
        dib = cb * (ub - v_n - eb - r * ib) * inv_l
        dic = cc * (uc - v_n - ec - r * ic) * inv_l
        p_elec = ca * ua * ia + cb * ub * ib + cc * uc * ic
    else:
        v_n = 0.5 * v_bus
        dia = 0.0
        dib = 0.0
        dic = 0.0
        p_elec = 0.0
    t_e = 0.5 * p[P_KT] * (fa * ia + fb * ib + fc * ic)
    t_load = u[U_TLOAD]
    accel, t_f = acceleration(omega, t_e, t_load, p)
    dtheta = 0.0 if p[P_LOCK] != 0.0 else omega
    return ((dia, dib, dic, accel, dtheta, int_rate, p_elec, r * (ia * ia + ib * ib + ic * ic),
             t_load * omega, t_f * omega),
            (t_e, p_elec, v_n, duty, ea, eb, ec))


@kernel
def _topology(x, p, u, pattern, scratch):
    """Which phases conduct over the next substep, and at what terminal voltage (see
    :func:`_rates` for the tuple). A phase left alone with a current has it zeroed.
    ``scratch``: a (3, 3) work array."""
    v_bus = p[P_VBUS]
    r = p[P_R]
    conn = scratch[0]
    pwm = scratch[1]
    fixed = scratch[2]
    for k in range(3):
        conn[k] = 0.0
        pwm[k] = 0.0
        fixed[k] = 0.0
        i_k = x[X_IA + k]
        if pattern[k] != 0:
            conn[k] = 1.0
            pwm[k] = 1.0 if pattern[k] > 0 else 0.0
        elif i_k > 0.0:
            conn[k] = 1.0
        elif i_k < 0.0:
            conn[k] = 1.0
            fixed[k] = v_bus
    volts = _back_emfs(x[X_THETA], x[X_OMEGA], p)
    if u[U_ENABLE] != 0.0:
        duty = amplifier_duty(x[X_INT], _measured_current(x[X_IA], x[X_IA + 1], x[X_IA + 2],
                                                          pattern), u[U_VREF], p)[0]
    else:
        duty = 0.0
    for _ in range(3):
        n = conn[0] + conn[1] + conn[2]
        if n == 0.0:
            hi = 0
            lo = 0
            for k in range(1, 3):
                if volts[k] > volts[hi]:
                    hi = k
                if volts[k] < volts[lo]:
                    lo = k
            if volts[hi] - volts[lo] > v_bus:
                conn[hi] = 1.0
                fixed[hi] = v_bus
                conn[lo] = 1.0
                fixed[lo] = 0.0
                continue
            break
        if n == 1.0:
            for k in range(3):
                if conn[k] != 0.0 and pattern[k] == 0:
                    conn[k] = 0.0
                    x[X_IA + k] = 0.0
            break
        v_n = 0.0
        for k in range(3):
            if conn[k] != 0.0:
                u_k = duty * v_bus if pwm[k] != 0.0 else fixed[k]
                v_n += u_k - volts[k] - r * x[X_IA + k]
        v_n /= n
        changed = False
        for k in range(3):
            if conn[k] == 0.0:
                v_t = v_n + volts[k]
                if v_t > v_bus:
                    conn[k] = 1.0
                    fixed[k] = v_bus
                    changed = True
                elif v_t < 0.0:
                    conn[k] = 1.0
                    fixed[k] = 0.0
                    changed = True
        if not changed:
            break
    return (conn[0], conn[1], conn[2], pwm[0], pwm[1], pwm[2], fixed[0], fixed[1], fixed[2])


@kernel
def _end_freewheel(x, pattern, topology, v_bus):
    """Set to zero a diode current that changed sign over the substep; keep Σ i = 0."""
    clamped = False
    for k in range(3):
        if pattern[k] == 0 and topology[k] != 0.0:
            i_k = x[X_IA + k]
            fixed = topology[6 + k]
            if (fixed == 0.0 and i_k < 0.0) or (fixed == v_bus and i_k > 0.0):
                x[X_IA + k] = 0.0
                clamped = True
    if clamped:
        total = x[X_IA] + x[X_IA + 1] + x[X_IA + 2]
        carriers = 0
        for k in range(3):
            if x[X_IA + k] != 0.0:
                carriers += 1
        if carriers > 0:
            for k in range(3):
                if x[X_IA + k] != 0.0:
                    x[X_IA + k] -= total / carriers


@kernel
def _until_diode_current_ends(x, rates, pattern, topology, h: float) -> float:
    """``h`` [s] cut to end just past the predicted zero of a freewheeling current (from its
    present rate ``rates``), so the diode turns off on time rather than at the end of a step
    that overshoots (which would lose the overshoot's magnetic energy at the clamp)."""
    for k in range(3):
        if pattern[k] == 0 and topology[k] != 0.0:
            i_k = x[X_IA + k]
            di_k = rates[k]
            if i_k * di_k < 0.0:
                t_zero = -i_k / di_k
                if t_zero < h:
                    h = max(t_zero * (1.0 + 1e-3), _MIN_STEP)
    return h


@kernel
def advance_switching(x, p, u, t0: float, dt: float, y) -> bool:
    """Advance state ``x`` from ``t0`` over ``dt`` [s] with inputs ``u`` held; write outputs ``y``.
    False, with the state where it stopped, if the step would take more than
    ``MAX_SUBSTEP_FACTOR`` times the substeps of ``dt`` at ``dt_internal`` (plus
    ``MAX_EXTRA_SUBSTEPS``): a speed so high that the 1/40-commutation rule makes the substeps
    vanish, which only a runaway (an unstable co-simulation) reaches."""
    scratch = np.zeros((3, 3))
    stage = np.zeros(N_INTEGRATED)
    pp = p[P_PP]
    v_bus = p[P_VBUS]
    enabled = u[U_ENABLE] != 0.0
    if not enabled:
        x[X_INT] = 0.0
    t = t0
    t_end = t0 + dt
    sector = hall_sector(pp * x[X_THETA])
    budget = MAX_SUBSTEP_FACTOR * math.ceil(dt / p[P_H]) + MAX_EXTRA_SUBSTEPS
    while t_end - t > 1e-12 * max(1.0, abs(t_end)):
        budget -= 1
        if budget < 0:
            return False
        h = min(p[P_H], t_end - t)
        omega_e = pp * x[X_OMEGA]
        if omega_e != 0.0:
            h = min(h, SECTOR_WIDTH / (STEPS_PER_COMMUTATION * abs(omega_e)))
            t_edge = time_to_edge(pp * x[X_THETA], omega_e)
            if t_edge < h:
                h = max(t_edge * (1.0 + 1e-7) + _MIN_STEP, _MIN_STEP)
                if t + h > t_end:
                    h = t_end - t
        pattern = phase_pattern(sector, u[U_DIR], enabled)
        topology = _topology(x, p, u, pattern, scratch)
        ia = x[X_IA]
        ib = x[X_IA + 1]
        ic = x[X_IA + 2]
        w = x[X_OMEGA]
        th = x[X_THETA]
        xi = x[X_INT]
        k1 = _rates(ia, ib, ic, w, th, xi, p, u, pattern, topology)[0]
        h = _until_diode_current_ends(x, k1, pattern, topology, h)
        t_stop = time_to_stop(w, k1[3], p)
        stops = t_stop <= h
        if stops:
            h = max(t_stop, _MIN_STEP)
        half = 0.5 * h
        k2 = _rates(ia + half * k1[0], ib + half * k1[1], ic + half * k1[2], w + half * k1[3],
                    th + half * k1[4], xi + half * k1[5], p, u, pattern, topology)[0]
        k3 = _rates(ia + half * k2[0], ib + half * k2[1], ic + half * k2[2], w + half * k2[3],
                    th + half * k2[4], xi + half * k2[5], p, u, pattern, topology)[0]
        k4, extra = _rates(ia + h * k3[0], ib + h * k3[1], ic + h * k3[2], w + h * k3[3],
                           th + h * k3[4], xi + h * k3[5], p, u, pattern, topology)
        sixth = h / 6.0
        for j in range(N_INTEGRATED):
            stage[j] = sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        for j in range(N_INTEGRATED):
            x[j] += stage[j]
        _end_freewheel(x, pattern, topology, v_bus)
        x[X_OMEGA] = stick(w, x[X_OMEGA], extra[0], u[U_TLOAD], p, stops)
        x[X_THETA] = wrap_angle(x[X_THETA])
        x[X_INT] = min(max(x[X_INT], -1.0), 1.0)
        t += h
        new_sector = hall_sector(pp * x[X_THETA])
        if new_sector != sector:
            record_edge(x, sector, new_sector, t)
            sector = new_sector
    x[X_TIME] = t_end
    switching_outputs(x, p, u, y)
    return True


@kernel
def switching_outputs(x, p, u, y) -> None:
    """Outputs ``y`` consistent with state ``x`` and inputs ``u``."""
    scratch = np.zeros((3, 3))
    v_bus = p[P_VBUS]
    theta_e = wrap_angle(p[P_PP] * x[X_THETA])
    pattern = phase_pattern(hall_sector(theta_e), u[U_DIR], u[U_ENABLE] != 0.0)
    topology = _topology(x, p, u, pattern, scratch)
    t_e, p_elec, v_n, duty, ea, eb, ec = _rates(x[X_IA], x[X_IA + 1], x[X_IA + 2], x[X_OMEGA],
                                                x[X_THETA], x[X_INT], p, u, pattern,
                                                topology)[1]
    emfs = (ea, eb, ec)
    n = topology[0] + topology[1] + topology[2]
    for k in range(3):
        y[Y_EA + k] = emfs[k]
        y[Y_IA + k] = x[X_IA + k]
        if topology[k] != 0.0 and n >= 2.0:
            u_k = duty * v_bus if topology[3 + k] != 0.0 else topology[6 + k]
            y[Y_VA + k] = u_k - v_n
        else:
            y[Y_VA + k] = emfs[k]
    ha, hb, hc = hall_states(theta_e)
    y[Y_HA] = ha
    y[Y_HA + 1] = hb
    y[Y_HA + 2] = hc
    y[Y_TE] = t_e
    y[Y_PELEC] = p_elec
    y[Y_IDC] = p_elec / v_bus
    y[Y_THETA_E] = theta_e
    y[Y_HALL_SPEED] = hall_speed(x, p, x[X_TIME])
    y[Y_DUTY] = duty
    y[Y_VN] = v_n
