"""Open-water test of a propeller in ITTC's conventions: the towing carriage and its dynamometer.

A propeller in open water is towed at the advance speed V_A with its shaft held at a fixed rate of
revolution n [rev/s] (ITTC 7.5-02-03-02.1). Its loads are reduced to

    J = V_A/(n D),   K_T = T/(ρ n² D⁴),   K_Q = Q/(ρ n² D⁵),   η₀ = J K_T/(2π K_Q) = T V_A/(Q ω)

with D the diameter and ρ the density; side force and hub moment alike, K_F = F/(ρ n² D⁴) and
K_M = M/(ρ n² D⁵). At J = 0 (bollard) the figure of merit FM = T^{3/2}/(P √(2ρA)), A = πD²/4,
compares the shaft power P = Q ω with the ideal (momentum-theory) power of the same thrust.

:class:`OpenWaterRig` is the carriage as a co-simulation component: it sets the shaft speed and
angle, the advance speed and the blade settings (collective, and the cyclic as an amplitude and
the azimuth of its pitch maximum), and reduces the propeller's revolution-averaged loads to the
coefficients. With ``shaft_power`` > 0 the dynamometer holds that shaft power instead of the
rpm (at the same J): n is corrected each step by (P_target/P)^{1/3}, exact for loads that scale
with n² at fixed J, so it settles in a few steps (the Reynolds number's small effect aside).
"""

from __future__ import annotations

import math

from ccpp_cosim.model import Model, ModelError, real
from ccpp_cosim.propeller.geometry import underwater_ccpp
from ccpp_cosim.propeller.medium import sea_water

TWO_PI = 2.0 * math.pi


def thrust_coefficient(thrust: float, density: float, n: float, diameter: float) -> float:
    """K_T = T/(ρ n² D⁴) [1] for thrust ``thrust`` [N], ``density`` [kg/m3], ``n`` [rev/s],
    ``diameter`` [m]."""
    return thrust / (density * n * n * diameter ** 4)


def torque_coefficient(torque: float, density: float, n: float, diameter: float) -> float:
    """K_Q = Q/(ρ n² D⁵) [1] for shaft torque ``torque`` [N.m]."""
    return torque / (density * n * n * diameter ** 5)


def open_water_efficiency(advance_ratio: float, kt: float, kq: float) -> float:
    """η₀ = J K_T/(2π K_Q) [1]; 0 where the propeller absorbs no power (K_Q ≤ 0)."""
    return advance_ratio * kt / (TWO_PI * kq) if kq > 0.0 else 0.0


def figure_of_merit(thrust: float, power: float, density: float, diameter: float) -> float:
    """FM = T^{3/2}/(P √(2ρA)) [1], A = πD²/4: ideal over actual power of the thrust ``thrust``
    [N] at shaft power ``power`` [W]; 0 without positive thrust and power."""
    if thrust <= 0.0 or power <= 0.0:
        return 0.0
    area = math.pi * diameter * diameter / 4.0
    return thrust ** 1.5 / (power * math.sqrt(2.0 * density * area))


class OpenWaterRig(Model):
    """Towing carriage and dynamometer of an open-water test (see the module docstring).

    Parameters: ``rpm`` shaft speed n [rpm]; ``advance_ratio`` J [1]; ``diameter`` D [m] and
    ``density`` ρ [kg/m3] of the reduction (default: the underwater CCPP in sea water; set them
    to the propeller's); ``collective`` [deg]; ``cyclic_amplitude`` [deg] and ``cyclic_phase``
    [deg] (azimuth of the pitch maximum, from +y towards +z: cyclic1 = A cos φ, cyclic2 =
    A sin φ); ``shaft_power`` [W] (0: hold ``rpm``; > 0: hold this shaft power, starting at
    ``rpm``). Inputs: the propeller's revolution-averaged ``thrust`` [N], ``torque`` [N.m],
    ``force_y``, ``force_z`` [N], ``moment_y``, ``moment_z`` [N.m]. Outputs: ``omega`` [rad/s],
    ``shaft_angle`` [rad], ``v_axial`` V_A [m/s], the settings ``collective_out``, ``cyclic1``,
    ``cyclic2`` [deg], ``n_rpm`` [rpm], ``J``, ``KT``, ``KQ``, ``eta0``, ``KF``, ``KM``,
    ``FM`` [1], ``shaft_power_out`` [W], ``side_force`` [N] and its direction
    ``side_force_angle`` [deg, from +y towards +z], ``hub_moment`` [N.m] and
    ``hub_moment_angle`` [deg].
    """

    variables = (
        real("rpm", "parameter", 600.0, "rpm", "shaft speed n (the start value with shaft_power)"),
        real("advance_ratio", "parameter", 0.0, "1", "advance ratio J = V_A/(n D)"),
        real("diameter", "parameter", 2.0 * underwater_ccpp().radius, "m",
             "propeller diameter D of the reduction"),
        real("density", "parameter", sea_water().density, "kg/m3", "water density of the reduction"),
        real("collective", "parameter", 20.0, "deg", "collective pitch setting", tunable=True),
        real("cyclic_amplitude", "parameter", 0.0, "deg", "cyclic pitch amplitude", tunable=True),
        real("cyclic_phase", "parameter", 0.0, "deg",
             "azimuth of the cyclic's pitch maximum, from +y towards +z", tunable=True),
        real("shaft_power", "parameter", 0.0, "W", "shaft power held (0: hold rpm)"),
        real("thrust", "input", 0.0, "N", "propeller thrust, revolution average"),
        real("torque", "input", 0.0, "N.m", "shaft torque absorbed, revolution average"),
        real("force_y", "input", 0.0, "N", "side force along +y, revolution average"),
        real("force_z", "input", 0.0, "N", "side force along +z, revolution average"),
        real("moment_y", "input", 0.0, "N.m", "hub moment about +y, revolution average"),
        real("moment_z", "input", 0.0, "N.m", "hub moment about +z, revolution average"),
        real("omega", "output", 0.0, "rad/s", "shaft speed"),
        real("shaft_angle", "output", 0.0, "rad", "shaft angle, in [0, 2 pi)"),
        real("v_axial", "output", 0.0, "m/s", "advance speed V_A"),
        real("collective_out", "output", 0.0, "deg", "collective pitch to the propeller"),
        real("cyclic1", "output", 0.0, "deg", "cyclic 1 (excess at +y) to the propeller"),
        real("cyclic2", "output", 0.0, "deg", "cyclic 2 (excess at +z) to the propeller"),
        real("n_rpm", "output", 0.0, "rpm", "shaft speed n"),
        real("J", "output", 0.0, "1", "advance ratio V_A/(n D)"),
        real("KT", "output", 0.0, "1", "thrust coefficient T/(rho n^2 D^4)"),
        real("KQ", "output", 0.0, "1", "torque coefficient Q/(rho n^2 D^5)"),
        real("eta0", "output", 0.0, "1", "open-water efficiency J KT/(2 pi KQ)"),
        real("KF", "output", 0.0, "1", "side-force coefficient |F|/(rho n^2 D^4)"),
        real("KM", "output", 0.0, "1", "hub-moment coefficient |M|/(rho n^2 D^5)"),
        real("FM", "output", 0.0, "1", "figure of merit T^1.5/(P sqrt(2 rho A))"),
        real("shaft_power_out", "output", 0.0, "W", "shaft power Q omega"),
        real("side_force", "output", 0.0, "N", "side force magnitude"),
        real("side_force_angle", "output", 0.0, "deg", "side force direction from +y to +z"),
        real("hub_moment", "output", 0.0, "N.m", "hub moment magnitude"),
        real("hub_moment_angle", "output", 0.0, "deg", "hub moment direction from +y to +z"),
    )
    default_step = 1e-3
    default_stop_time = 0.02

    def initialize(self, start_time: float) -> None:
        self.require_positive("rpm", "diameter", "density")
        self.require_non_negative("shaft_power", "cyclic_amplitude")
        self.require_finite(["advance_ratio", "collective", "cyclic_phase"])
        self._n = self.rpm / 60.0
        self._start = start_time
        self._steps = 0
        self._reduce_loads()
        self._set_drive(start_time)

    def step(self, t: float, dt: float) -> None:
        self.require_finite_inputs()
        # The inputs are the loads at the speed this rig output last (self._n).
        self._reduce_loads()
        self._steps += 1
        if self.shaft_power > 0.0:
            if self.torque > 0.0:
                self._n *= (self.shaft_power / (self.torque * TWO_PI * self._n)) ** (1.0 / 3.0)
            elif self._steps > 1:
                raise ModelError(f"shaft_power = {self.shaft_power!r} W cannot be held: the "
                                 f"propeller absorbs no power (torque {self.torque!r} N.m)")
        self._set_drive(t + dt)

    def _set_drive(self, time: float) -> None:
        """Shaft speed and angle, advance speed and blade settings for the next step."""
        n = self._n
        self.omega = TWO_PI * n
        self.shaft_angle = math.fmod(self.omega * (time - self._start), TWO_PI)
        self.v_axial = self.advance_ratio * n * self.diameter
        self.collective_out = self.collective
        phase = math.radians(self.cyclic_phase)
        self.cyclic1 = self.cyclic_amplitude * math.cos(phase)
        self.cyclic2 = self.cyclic_amplitude * math.sin(phase)
        self.n_rpm = 60.0 * n

    def _reduce_loads(self) -> None:
        """The coefficients of the loads on the inputs, made at shaft speed self._n."""
        n, diameter, density = self._n, self.diameter, self.density
        self.J = self.advance_ratio
        self.KT = thrust_coefficient(self.thrust, density, n, diameter)
        self.KQ = torque_coefficient(self.torque, density, n, diameter)
        self.eta0 = open_water_efficiency(self.J, self.KT, self.KQ)
        self.side_force = math.hypot(self.force_y, self.force_z)
        self.side_force_angle = math.degrees(math.atan2(self.force_z, self.force_y))
        self.hub_moment = math.hypot(self.moment_y, self.moment_z)
        self.hub_moment_angle = math.degrees(math.atan2(self.moment_z, self.moment_y))
        self.KF = thrust_coefficient(self.side_force, density, n, diameter)
        self.KM = torque_coefficient(self.hub_moment, density, n, diameter)
        self.shaft_power_out = self.torque * TWO_PI * n
        self.FM = figure_of_merit(self.thrust, self.shaft_power_out, density, diameter)
