"""Rotor geometry: blades, radii, chord and twist, the stations the blade-element sums run over.

Axes and angles used by the whole propeller package (hull-fixed frame):

* x along the shaft, positive in the vehicle's forward direction: positive thrust pushes the
  vehicle forward. Positive shaft speed ω is a right-handed rotation about +x.
* y, z: side axes fixed to the hull, (x, y, z) right-handed. Azimuth ψ is measured about +x from
  +y (ψ = 0: the blade points along +y; ψ = 90°: along +z). Blade i (1-based) is at
  ψ_i = shaft_angle + (i − 1)·2π/N_b.
* Blade pitch θ is the section's geometric pitch at the pitch reference station, measured from the
  plane of rotation, positive for forward thrust at positive ω. The local pitch at radius r is
  θ + twist(r) − twist(r_ref).
* Rake ε: the blade's generator line tilted aft (towards −x) by ε, ITTC's rake angle; the
  section at radius r sits at x = −r tan ε. Positive rake turns each blade's thrust outward by ε
  (:mod:`ccpp_cosim.propeller.elements`). Skew (the sections displaced round the disc) is not
  modelled: blade pitch turns the whole blade, so a skewed section sees the same pitch at an
  azimuth a few degrees off, which shifts the phase of the once-per-revolution loads by the
  skew of the loaded sections and changes nothing of the revolution average at zero cyclic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller.airfoil import (QpropAirfoil, TableAirfoil, symmetric_naca0009,
                                          thesis_naca0009)
from ccpp_cosim.propeller.medium import Medium, air, sea_water

#: A distribution along the blade: a constant, or a table of (r/R [1], value) pairs.
Distribution = float | Sequence[tuple[float, float]]

INCH = 0.0254

# Slots of Rotor.kernel_constants: the rotor's scalars as the compiled kernels take them, each
# computed once, with the arithmetic the Python formulas that use them had.
(K_RADIUS, K_DR, K_ANNULUS_AREA, K_DISC_AREA, K_DENSITY, K_VISCOSITY, K_SOUND, K_N_BLADES,
 K_LOAD_SCALE, K_MOMENT_SCALE, K_HUB_FACTOR_4, K_HUB_FACTOR_5, K_HALF_LIFT_SLOPE,
 K_CHORD_MOMENT, K_TIP_LOSS, K_FD_FLOOR) = range(16)


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ModelError(f"{name} = {value!r} is not a finite number")
    return float(value)


def _evaluate(name: str, distribution: Distribution, r_over_r: np.ndarray) -> np.ndarray:
    """A constant or tabulated distribution at ``r_over_r`` (linear interpolation, held flat
    beyond the table's ends)."""
    if isinstance(distribution, (int, float)) and not isinstance(distribution, bool):
        return np.full_like(r_over_r, _finite(name, distribution))
    table = np.asarray(distribution, dtype=float)
    if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] < 2:
        raise ModelError(f"{name} = {distribution!r} must be a number or a table of "
                         "(r/R, value) pairs with at least two rows")
    if not np.all(np.isfinite(table)):
        raise ModelError(f"{name} = {distribution!r} has non-finite entries")
    if np.any(np.diff(table[:, 0]) <= 0) or table[0, 0] < 0 or table[-1, 0] > 1:
        raise ModelError(f"{name}: the r/R column {table[:, 0].tolist()} must increase "
                         "strictly within [0, 1]")
    return np.interp(r_over_r, table[:, 0], table[:, 1])


@dataclass(frozen=True)
class Rotor:
    """A propeller: geometry, section, medium and the discretisation the load sums use.

    ``n_blades`` [1]; ``radius`` tip radius R [m]; ``hub_radius`` [m] (blade root); ``chord`` [m]
    and ``twist`` [rad] constant or tables of (r/R, value); ``pitch_ref_station`` r/R [1] where the
    blade pitch is defined; ``airfoil`` the section; ``medium`` the fluid; ``n_stations`` radial
    blade elements per blade (≥ 20, equal widths, evaluated at their midpoints); ``n_azimuth``
    azimuth points of the revolution average (a multiple of 4, ≥ 8); ``tip_loss`` Prandtl's tip
    factor on or off; ``rake`` ε [rad], positive aft (|ε| ≤ 30°). Construction checks
    everything and raises ModelError on bad values.
    """

    name: str
    n_blades: int
    radius: float
    hub_radius: float
    chord: Distribution
    twist: Distribution
    pitch_ref_station: float
    airfoil: QpropAirfoil | TableAirfoil
    medium: Medium
    n_stations: int = 24
    n_azimuth: int = 16
    tip_loss: bool = True
    rake: float = 0.0
    # Derived arrays (per station), filled in by __post_init__.
    r: np.ndarray = field(init=False, repr=False, compare=False)
    dr: float = field(init=False, repr=False, compare=False)
    chord_at: np.ndarray = field(init=False, repr=False, compare=False)
    twist_at: np.ndarray = field(init=False, repr=False, compare=False)
    airfoil_params: np.ndarray = field(init=False, repr=False, compare=False)
    azimuth_grid: np.ndarray = field(init=False, repr=False, compare=False)
    rake_factors: np.ndarray = field(init=False, repr=False, compare=False)
    kernel_constants: np.ndarray = field(init=False, repr=False, compare=False)
    station_table: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.n_blades, bool) or not isinstance(self.n_blades, int) \
                or self.n_blades < 1:
            raise ModelError(f"n_blades = {self.n_blades!r} must be a positive integer")
        radius = _finite("radius", self.radius)
        hub = _finite("hub_radius", self.hub_radius)
        if radius <= 0:
            raise ModelError(f"radius = {radius!r} m must be positive")
        if hub < 0:
            raise ModelError(f"hub_radius = {hub!r} m must be non-negative")
        if hub >= radius:
            raise ModelError(f"hub_radius = {hub!r} m must be smaller than radius = {radius!r} m")
        if isinstance(self.n_stations, bool) or not isinstance(self.n_stations, int) \
                or self.n_stations < 20:
            raise ModelError(f"n_stations = {self.n_stations!r} must be an integer ≥ 20")
        if isinstance(self.n_azimuth, bool) or not isinstance(self.n_azimuth, int) \
                or self.n_azimuth < 8 or self.n_azimuth % 4:
            raise ModelError(f"n_azimuth = {self.n_azimuth!r} must be a multiple of 4, ≥ 8")
        rake = _finite("rake", self.rake)
        if abs(rake) > math.radians(30.0):
            raise ModelError(f"rake = {math.degrees(rake):.6g} deg must lie within ±30 deg "
                             "(the first-order rake model, elements module)")
        object.__setattr__(self, "rake_factors", np.array([math.cos(rake), math.sin(rake)]))
        ref = _finite("pitch_ref_station", self.pitch_ref_station)
        if not hub / radius <= ref <= 1.0:
            raise ModelError(f"pitch_ref_station = {ref!r} must lie on the blade, in "
                             f"[{hub / radius:.4g}, 1]")
        dr = (radius - hub) / self.n_stations
        r = hub + dr * (np.arange(self.n_stations) + 0.5)
        chord = _evaluate("chord", self.chord, r / radius)
        chord_values = (np.asarray(self.chord, dtype=float)[:, 1]
                        if np.ndim(self.chord) == 2 else chord)
        if np.any(chord <= 0) or np.any(chord_values <= 0):
            raise ModelError(f"chord = {self.chord!r} m must be positive along the blade "
                             f"(smallest {chord.min():.6g} m)")
        twist = _evaluate("twist", self.twist, r / radius)
        twist_ref = _evaluate("twist", self.twist, np.array([ref]))[0]
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "dr", dr)
        object.__setattr__(self, "chord_at", chord)
        object.__setattr__(self, "twist_at", twist - twist_ref)
        object.__setattr__(self, "airfoil_params", self.airfoil.params)
        object.__setattr__(self, "azimuth_grid",
                           (2.0 * math.pi / self.n_azimuth) * np.arange(self.n_azimuth))
        object.__setattr__(self, "station_table", np.array([r, chord, twist - twist_ref]))
        object.__setattr__(self, "kernel_constants", self._kernel_constants())

    def _kernel_constants(self) -> np.ndarray:
        """The ``K_*`` slots: R, dr [m], swept annulus and disc areas [m2], the medium
        (ρ [kg/m3], μ [Pa.s], a [m/s]), N_b, the revolution-average weight N_b/n_azimuth·dr [m],
        the hub-moment scale ρπR³ [kg], 1 − (R_h/R)⁴ and 1 − (R_h/R)⁵ [1], ½N_b·CLα [1/rad],
        Σ c r [m2], the tip-loss switch and the finite-difference floor 10⁻³R [m]."""
        medium, hub_ratio = self.medium, self.hub_radius / self.radius
        values = np.empty(16)
        values[K_RADIUS], values[K_DR] = self.radius, self.dr
        values[K_ANNULUS_AREA], values[K_DISC_AREA] = self.annulus_area, math.pi * self.radius ** 2
        values[K_DENSITY], values[K_VISCOSITY] = medium.density, medium.viscosity
        values[K_SOUND], values[K_N_BLADES] = medium.speed_of_sound, self.n_blades
        values[K_LOAD_SCALE] = self.n_blades / self.n_azimuth * self.dr
        values[K_MOMENT_SCALE] = medium.density * math.pi * self.radius ** 3
        values[K_HUB_FACTOR_4], values[K_HUB_FACTOR_5] = 1.0 - hub_ratio ** 4, 1.0 - hub_ratio ** 5
        values[K_HALF_LIFT_SLOPE] = 0.5 * self.n_blades * self.airfoil.cla
        values[K_CHORD_MOMENT] = float(self.chord_at @ self.r)
        values[K_TIP_LOSS], values[K_FD_FLOOR] = float(self.tip_loss), 1e-3 * self.radius
        return values

    @property
    def annulus_area(self) -> float:
        """Swept area between hub and tip [m2]."""
        return math.pi * (self.radius ** 2 - self.hub_radius ** 2)

    @property
    def local_solidity(self) -> np.ndarray:
        """σ′ = N_b·c/(2πr) at each station [1]."""
        return self.n_blades * self.chord_at / (2.0 * math.pi * self.r)

    def with_changes(self, **changes: object) -> Rotor:
        """A copy with some fields replaced (checked again)."""
        return replace(self, **changes)


def thesis_bench() -> Rotor:
    """The thesis bench rotor (thesis §3.4): 7 in diameter, 2 blades, air, Table 3.3 section.

    R = 3.5 in = 0.0889 m. The thesis gives neither chord nor root; it calls the blades "tapered
    and symmetric" and names no twist. Chosen: a constant 20 mm chord (the value the reference
    file's quasi-steady estimate uses; with it Re ≈ 0.8e5 at 0.75 R and 8000 rpm, matching the
    thesis' "Re about 100000"), no twist (a variable-pitch blade of this kind is flat), and a
    15 mm root radius (the blade grips of a 19 mm-thick hollow-shaft pitch unit, Table 3.2).
    """
    return Rotor("thesis bench", n_blades=2, radius=3.5 * INCH, hub_radius=0.015, chord=0.02,
                 twist=0.0, pitch_ref_station=0.75, airfoil=thesis_naca0009(), medium=air())


def underwater_ccpp() -> Rotor:
    """An underwater CCPP (the paper's four-bladed propeller; its dimensions are not published).

    Chosen: D = 0.25 m (R = 0.125 m), a size that fits behind a 0.3 m-class AUV hull like the
    paper's Fig. 16; hub radius 0.045 m (hub/tip 0.36: the hub houses the swash plate and the
    three push rods of the pitch linkage, so it is larger than a fixed-pitch hub); constant
    40 mm chord (expanded-area ratio ≈ 0.4, a common value for a four-bladed thruster);
    untwisted blades with the symmetric NACA 0009 section, because collective ±29° must give
    forward and reverse thrust alike and cyclic runs every section through negative α; pitch
    referenced at 0.7 R (the marine convention). At 430 rpm and 20° collective in hover it gives
    47 N of thrust for 1.0 N·m of torque (≈ 1.3 A at the paper motor's kt = 0.8 N·m/A), a few
    hundred rpm being what that motor (ke = 0.8 V·s/rad) reaches on a 24–48 V bus. Rake 0: the
    paper names rake as a source of side thrust (§3) but gives no angle; with none the reference
    results stay those of the unraked blade, and the propeller's ``rake`` parameter sets one
    (docs/open-water.md shows what 10° changes).
    """
    return Rotor("underwater CCPP", n_blades=4, radius=0.125, hub_radius=0.045, chord=0.04,
                 twist=0.0, pitch_ref_station=0.7, airfoil=symmetric_naca0009(),
                 medium=sea_water())


PRESETS = {0: underwater_ccpp, 1: thesis_bench}
