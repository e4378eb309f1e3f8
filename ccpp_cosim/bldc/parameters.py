"""Parameters of the CCPP's BLDC motor and drive: the paper's Table 2 and the drive's defaults.

Table 2 (paper §3.2) gives the motor; the paper gives no bus voltage and no amplifier data, so those
defaults are this project's choices, justified in ``fmus/bldc/README.md``:

- ``V_bus = 80 V``: the top of the 20–80 V range of Advanced Motion Controls' brushless PWM servo
  amplifiers of the kind the rig uses. With ke = 0.80195 V/(rad/s) (84 V/krpm: a low-speed,
  high-torque frameless motor) full duty gives a no-load speed of 99.8 rad/s = 953 rpm; a propeller
  load brings that down, and a 10 V reference still leaves headroom above the operating speed.
- ``I_peak = 25 A`` and ``k_ref = 2.5 A/V``: a 25 A peak amplifier, 10 V reference = peak current
  in torque mode (20 N.m at kt = 0.80057 N.m/A).
- ``f_current = 1000 Hz``: current-loop crossover of the amplifier's PI, zero on the winding pole R/L.
- ``dt_internal = 40 µs``: the largest switching-mode step the reference's rule allows at the
  motor's top speed (≤ 1/40 of a commutation interval: 10/(6·953 rpm)/40 = 44 µs); below top speed
  the rule is applied at the present speed as well. The reference quotes 10 µs for an integrator
  that steps over the commutation instants; this one ends its substeps on the Hall edges and the
  diodes' turn-off, so at 40 µs its mean torque is within 1·10⁻⁵ of a 1 µs run over the operating
  range (``tests/test_bldc.py`` asserts < 3·10⁻⁴, that integrator's figure at 10 µs), with a
  quarter of the substeps: 2–3× faster than at 10 µs (``bench/bldc_speed.py``).

Amplitude convention: ke and kt are line-to-line constants. The per-phase trapezoid has amplitude
E = ke·ω/2 and torque coefficient kt/2, so two phases in series at current I give a line-to-line
back-EMF ke·ω and a torque kt·I.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class SimulationMode(IntEnum):
    """The ``mode`` parameter."""

    SWITCHING = 0      #: three phases, Hall commutation, freewheel diodes (PWM duty-averaged)
    AVERAGE = 1        #: the same motor and drive as an equivalent DC machine (no commutation)
    FIRST_ORDER = 2    #: the thesis's eq. 4.1: dω/dt = k_g·(ω_des − ω)


class AmplifierMode(IntEnum):
    """The ``amp_mode`` parameter: what the 0–10 V reference commands."""

    VOLTAGE = 0        #: duty = v_ref / 10 V (with the current limit as an override)
    CURRENT = 1        #: current (torque) = k_ref · v_ref, limited to I_peak


@dataclass(frozen=True)
class BldcParameters:
    """Defaults of every BLDC model parameter, SI units.

    Motor (paper Table 2): ``kt`` [N.m/A], ``ke`` [V/(rad/s)], ``J`` [kg.m2] motor and driven load,
    ``poles`` [1] (12 poles = 6 pole pairs), ``R`` [Ohm] and ``L`` [H] per phase.
    Friction (zero by default): ``B`` viscous [N.m.s/rad], ``T_coulomb`` [N.m].
    Drive: ``V_bus`` [V], ``I_peak`` current limit [A], ``k_ref`` torque-mode gain [A/V],
    ``f_current`` current-loop crossover [Hz], ``v_ref_full`` reference of full duty [V].
    Thesis model: ``k_g`` [1/s].  Numerics: ``dt_internal`` maximum internal step of the switching mode [s],
    ``dt_average`` step of the average-value and first-order modes [s],
    ``hall_timeout`` [s] after which the Hall speed reads zero.
    """

    kt: float = 0.80057
    ke: float = 0.80195
    J: float = 0.000465815875
    poles: int = 12
    R: float = 0.8
    L: float = 4.65e-3
    B: float = 0.0
    T_coulomb: float = 0.0
    V_bus: float = 80.0
    I_peak: float = 25.0
    k_ref: float = 2.5
    f_current: float = 1000.0
    v_ref_full: float = 10.0
    k_g: float = 20.0
    dt_internal: float = 40e-6
    dt_average: float = 100e-6
    hall_timeout: float = 0.1

    @property
    def pole_pairs(self) -> int:
        return self.poles // 2


DEFAULTS = BldcParameters()

#: Range of the amplifier reference input [V].
V_REF_MIN = 0.0
V_REF_MAX = 10.0

#: An internal step is at most this fraction of a commutation interval (60° electrical).
STEPS_PER_COMMUTATION = 40
