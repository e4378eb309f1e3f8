"""The CCPP's BLDC motor with Hall sensors and servo amplifier, as a :class:`Model`.

Inputs: ``v_ref`` [V] amplifier reference 0–10 V, ``enable`` (false: all switches open),
``direction`` (+1/−1), ``T_load`` [N.m] (positive opposes positive rotation).
Outputs: ``T_e`` [N.m], ``omega_m`` [rad/s], ``speed_rpm`` [rpm], ``hall_speed_rpm`` [rpm] (from
Hall edges, what the controller sees), ``theta_m`` and ``theta_e`` [rad] in [0, 2π), phase voltages
``v_a v_b v_c`` [V] (terminal minus star point), currents ``i_a i_b i_c`` [A], back-EMFs
``e_a e_b e_c`` [V], Hall states ``hall_a hall_b hall_c`` (0/1), DC-bus current ``i_dc`` [A],
electrical power from the bus ``P_elec`` [W], PWM ``duty`` [1].
Parameters: ``mode`` (0 switching, 1 average-value, 2 thesis first-order), ``amp_mode``
(0 voltage/duty, 1 current/torque), Table 2's ``kt ke J poles R L``, friction ``B T_coulomb``,
drive ``V_bus I_peak k_ref f_current``, ``k_g``, steps ``dt_internal dt_average``,
``hall_timeout``, initial ``omega_0 theta_m_0``, ``lock_rotor``.
Defaults: :data:`ccpp_cosim.bldc.parameters.DEFAULTS`.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ccpp_cosim.bldc import layout as ix
from ccpp_cosim.bldc import step as kernel_step
from ccpp_cosim.bldc.amplifier import current_loop_gains
from ccpp_cosim.bldc.average import average_outputs
from ccpp_cosim.bldc.first_order import first_order_outputs
from ccpp_cosim.bldc.parameters import DEFAULTS, V_REF_MAX, V_REF_MIN, AmplifierMode, SimulationMode
from ccpp_cosim.bldc.step import RAD_S_TO_RPM
from ccpp_cosim.bldc.switching import switching_outputs
from ccpp_cosim.model import (FastInterface, Model, ModelError, Variable, boolean, integer, real,
                              values_getter, values_setter)

__all__ = ["BldcMotor", "RAD_S_TO_RPM"]


def _variables() -> tuple[Variable, ...]:
    d = DEFAULTS
    return (
        real("v_ref", "input", 0.0, "V", "amplifier reference, 0-10 V"),
        boolean("enable", "input", True, "drive enable; false opens all switches"),
        integer("direction", "input", 1, "rotation direction, +1 or -1"),
        real("T_load", "input", 0.0, "N.m", "load torque, positive opposes positive rotation"),
        real("T_e", "output", 0.0, "N.m", "electromagnetic torque"),
        real("omega_m", "output", 0.0, "rad/s", "shaft speed"),
        real("speed_rpm", "output", 0.0, "rpm", "shaft speed"),
        real("hall_speed_rpm", "output", 0.0, "rpm", "shaft speed measured from Hall edges"),
        real("theta_m", "output", 0.0, "rad", "mechanical rotor angle in [0, 2 pi)"),
        real("theta_e", "output", 0.0, "rad", "electrical rotor angle in [0, 2 pi)"),
        real("v_a", "output", 0.0, "V", "phase a voltage (terminal minus star point)"),
        real("v_b", "output", 0.0, "V", "phase b voltage (terminal minus star point)"),
        real("v_c", "output", 0.0, "V", "phase c voltage (terminal minus star point)"),
        real("i_a", "output", 0.0, "A", "phase a current"),
        real("i_b", "output", 0.0, "A", "phase b current"),
        real("i_c", "output", 0.0, "A", "phase c current"),
        real("e_a", "output", 0.0, "V", "phase a back-EMF"),
        real("e_b", "output", 0.0, "V", "phase b back-EMF"),
        real("e_c", "output", 0.0, "V", "phase c back-EMF"),
        integer("hall_a", "output", 0, "Hall sensor a state (0/1)"),
        integer("hall_b", "output", 0, "Hall sensor b state (0/1)"),
        integer("hall_c", "output", 0, "Hall sensor c state (0/1)"),
        real("i_dc", "output", 0.0, "A", "DC bus current"),
        real("P_elec", "output", 0.0, "W", "electrical power drawn from the DC bus"),
        real("duty", "output", 0.0, "1", "PWM duty of the driven bridge leg"),
        integer("mode", "parameter", int(SimulationMode.SWITCHING),
                "0 switching, 1 average-value, 2 thesis first-order speed model (eq. 4.1)"),
        integer("amp_mode", "parameter", int(AmplifierMode.VOLTAGE),
                "amplifier: 0 voltage (duty = v_ref/10 V), 1 current (i = k_ref v_ref)"),
        real("kt", "parameter", d.kt, "N.m/A", "torque constant (Table 2)"),
        real("ke", "parameter", d.ke, "V.s/rad", "line-to-line back-EMF constant (Table 2)"),
        real("J", "parameter", d.J, "kg.m2", "inertia of motor and driven load (Table 2)"),
        integer("poles", "parameter", d.poles, "number of poles (Table 2), even"),
        real("R", "parameter", d.R, "Ohm", "phase winding resistance (Table 2)"),
        real("L", "parameter", d.L, "H", "phase equivalent inductance (Table 2)"),
        real("B", "parameter", d.B, "N.m.s/rad", "viscous friction coefficient"),
        real("T_coulomb", "parameter", d.T_coulomb, "N.m", "Coulomb friction torque"),
        real("V_bus", "parameter", d.V_bus, "V", "DC bus voltage"),
        real("I_peak", "parameter", d.I_peak, "A", "amplifier current limit"),
        real("k_ref", "parameter", d.k_ref, "A/V", "current-mode gain, current per reference volt"),
        real("f_current", "parameter", d.f_current, "Hz", "amplifier current-loop crossover"),
        real("k_g", "parameter", d.k_g, "1/s", "first-order model gain (thesis eq. 4.1)"),
        real("dt_internal", "parameter", d.dt_internal, "s", "max internal step, switching mode"),
        real("dt_average", "parameter", d.dt_average, "s", "internal step, average and first-order modes"),
        real("hall_timeout", "parameter", d.hall_timeout, "s",
             "Hall speed reads zero after this long without an edge"),
        real("omega_0", "parameter", 0.0, "rad/s", "initial shaft speed"),
        real("theta_m_0", "parameter", 0.0, "rad", "initial mechanical rotor angle"),
        boolean("lock_rotor", "parameter", False, "hold the rotor at theta_m_0 (locked-rotor test)"),
    )


class BldcMotor(Model):
    """BLDC motor, Hall sensors and servo amplifier (paper §3.2, eqs. 20-23, Table 2)."""

    variables: ClassVar[tuple[Variable, ...]] = _variables()
    default_step = 1e-3
    default_stop_time = 0.3

    def initialize(self, start_time: float) -> None:
        self._check_parameters()
        self._check_inputs()
        self._p = self._parameter_array()
        self._u = np.zeros(ix.N_U)
        self._x = np.zeros(ix.N_X)
        self._y = np.zeros(ix.N_Y)
        self._x[ix.X_OMEGA] = 0.0 if self.lock_rotor else self.omega_0
        self._x[ix.X_THETA] = self.theta_m_0 % (2.0 * math.pi)
        self._x[ix.X_T_EDGE] = -1.0
        self._x[ix.X_EDGE_SIGN] = 1.0
        self._x[ix.X_TIME] = start_time
        self._w0 = self.stored_energy()
        self._mode = int(self.mode)
        self._outputs = (switching_outputs, average_outputs,
                         first_order_outputs)[SimulationMode(self.mode)]
        self._reals = np.zeros(len(kernel_step.REAL_OUTPUTS))
        self._integers = np.zeros(len(kernel_step.INTEGER_OUTPUTS), dtype=np.int64)
        self._load_inputs()
        self._outputs(self._x, self._p, self._u, self._y)
        kernel_step.gather_outputs(self._x, self._y, self._reals, self._integers)
        self._store_outputs()

    def step(self, t: float, dt: float) -> None:
        self._load_inputs()
        self.step_fast(t, dt)
        self._store_outputs()

    def fast_interface(self) -> FastInterface:
        return FastInterface(self._u, _INPUT_NAMES, ((self._reals, kernel_step.REAL_OUTPUTS),
                                                     (self._integers,
                                                      kernel_step.INTEGER_OUTPUTS)))

    def step_fast(self, t: float, dt: float) -> None:
        done = kernel_step.bldc_step(self._mode, self._x, self._p, self._u, t, dt,
                                     self.dt_average, self._y, self._reals, self._integers)
        if done == kernel_step.BAD_INPUT:
            if not (math.isfinite(dt) and dt > 0.0):
                raise ModelError(f"dt = {dt!r} s must be positive and finite")
            self.publish_fast(outputs=False)
            self._check_inputs()
        elif done == kernel_step.RUNAWAY:
            raise ModelError(
                f"the switching model's internal steps vanish at shaft speed "
                f"{self._x[ix.X_OMEGA]:.4g} rad/s (load torque {self._u[ix.U_TLOAD]:.4g} N.m): "
                f"the motor is running away, as in an unstable co-simulation (a communication "
                f"step too long for the load's coupling to the shaft?)")

    # energy bookkeeping (J), for balances over a run

    def energies(self) -> dict[str, float]:
        """Integrated energies since initialize [J]: ``electrical_in`` at the phase terminals
        (= from the bus), ``copper``, ``load`` (work on the load torque), ``friction``,
        ``stored_change`` (kinetic + magnetic)."""
        x = self._x
        return {"electrical_in": x[ix.X_E_IN], "copper": x[ix.X_E_CU], "load": x[ix.X_E_LOAD],
                "friction": x[ix.X_E_FRIC], "stored_change": self.stored_energy() - self._w0}

    def stored_energy(self) -> float:
        """Kinetic ½Jω² plus magnetic ½L Σ i² [J] (L i² for the equivalent current, in series
        through two phases; none in the first-order mode, which has no inductance)."""
        x = self._x
        kinetic = 0.5 * self.J * x[ix.X_OMEGA] ** 2
        if self.mode == SimulationMode.SWITCHING:
            magnetic = 0.5 * self.L * float(np.sum(x[ix.X_IA:ix.X_IA + 3] ** 2))
        elif self.mode == SimulationMode.AVERAGE:
            magnetic = self.L * x[ix.X_IA] ** 2
        else:
            magnetic = 0.0
        return kinetic + magnetic

    # internals

    def _check_parameters(self) -> None:
        self.require_positive("kt", "ke", "J", "R", "L", "V_bus", "I_peak", "f_current", "k_g",
                              "dt_internal", "dt_average", "hall_timeout")
        self.require_non_negative("B", "T_coulomb", "k_ref")
        self.require_finite(["omega_0", "theta_m_0"])
        if self.poles <= 0 or self.poles % 2:
            raise ModelError(f"poles = {self.poles!r} must be a positive even number")
        if self.mode not in tuple(SimulationMode):
            raise ModelError(f"mode = {self.mode!r} must be 0 (switching), 1 (average) "
                             "or 2 (first-order)")
        if self.amp_mode not in tuple(AmplifierMode):
            raise ModelError(f"amp_mode = {self.amp_mode!r} must be 0 (voltage) or 1 (current)")

    def _check_inputs(self) -> None:
        v_ref = self.v_ref
        if not V_REF_MIN <= v_ref <= V_REF_MAX:  # also refuses NaN
            self.require_finite(["v_ref"])
            self.require_range("v_ref", V_REF_MIN, V_REF_MAX)
        if not math.isfinite(self.T_load):
            self.require_finite(["T_load"])
        if self.direction not in (1, -1):
            raise ModelError(f"direction = {self.direction!r} must be +1 or -1")

    def _parameter_array(self) -> np.ndarray:
        p = np.zeros(ix.N_P)
        kp, ki = current_loop_gains(self.f_current, self.R, self.L, self.V_bus)
        p[ix.P_R] = self.R
        p[ix.P_L] = self.L
        p[ix.P_KE] = self.ke
        p[ix.P_KT] = self.kt
        p[ix.P_J] = self.J
        p[ix.P_PP] = self.poles // 2
        p[ix.P_B] = self.B
        p[ix.P_TC] = self.T_coulomb
        p[ix.P_VBUS] = self.V_bus
        p[ix.P_IPEAK] = self.I_peak
        p[ix.P_KREF] = self.k_ref
        p[ix.P_KP] = kp
        p[ix.P_KI] = ki
        p[ix.P_WC] = 2.0 * math.pi * self.f_current
        p[ix.P_AMP] = float(self.amp_mode)
        p[ix.P_H] = self.dt_internal
        p[ix.P_KG] = self.k_g
        p[ix.P_VFULL] = V_REF_MAX
        p[ix.P_HALL_TIMEOUT] = self.hall_timeout
        p[ix.P_LOCK] = 1.0 if self.lock_rotor else 0.0
        return p

    def _load_inputs(self) -> None:
        self._u[:] = _inputs(self)

    def _store_outputs(self) -> None:
        _store_outputs(self, self._reals.tolist() + self._integers.tolist())


#: The inputs in the order of the input array u (layout U_*); enable and direction as 1.0/0.0
#: and ±1.0 once stored in it.
_INPUT_NAMES = ("v_ref", "enable", "direction", "T_load")
_inputs = values_getter(_INPUT_NAMES)
_store_outputs = values_setter(kernel_step.OUTPUT_NAMES)
