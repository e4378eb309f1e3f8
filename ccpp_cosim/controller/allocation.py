"""Thrust-vector allocation: (axial thrust, side force y, side force z) → pitch settings and rpm.

The paper's future-work goal (its Fig. 17): command the force and let the controller find the
settings. The allocation inverts the propeller model's revolution-averaged loads
(:func:`ccpp_cosim.propeller.loads.revolution_averaged`) in three stages.

1. A load map, built once per (rotor, advance speed, rpm range, propeller source) and cached in
   memory and in the temp dir. It uses the rotor's axial symmetry: rotating the cyclic vector C = θCyc1 + i·θCyc2 by
   an angle rotates the side force F_s = F_y + i·F_z by the same angle (exact for rotations by
   multiples of 2π/n_azimuth, and to the order of the azimuth discretisation otherwise), so
   thrust T and the complex side-force gain G = F_s·|C|/C depend on the collective and the cyclic
   magnitude |C| only. They are tabulated as coefficients T/n², G/n² over (collective, |C|) at
   one or more rpm slices, and interpolated by bicubic splines (linearly between slices). With no
   advance speed the coefficients barely depend on rpm (only the Reynolds correction of drag:
   ≈ 1–4 % from 200 to 800 rpm here), so one slice suffices; with an advance speed the advance
   ratio changes with rpm and several slices are used.
2. A bounded least-squares solve on the map (scipy ``least_squares``, warm-started from the last
   solution) for x = (θColl, θCyc1, θCyc2, n) within ±29°, ±20°, ±20° and [n_min, n_max]. Three
   forces and four unknowns: the fourth residual keeps the rpm at its nominal value with a small
   weight, so the pitch does the work (the fast actuator, the thesis' argument for variable pitch)
   and the rpm moves only when pitch alone cannot reach the demand.
3. A refinement on the propeller model itself: Newton steps on (θColl, θCyc1, θCyc2) at the
   solved rpm with the map's Jacobian and the model's residual, until the achieved vector is within
   ``refine_tolerance`` of the target.

Saturation: a demand outside the reachable set keeps the axial thrust and scales the side force
down along its own direction (bisection on the scale, on the map) to 97 % of the largest reachable
one (a margin for the map's interpolation error, so the refinement converges); if
the axial thrust alone is out of reach, the side force is dropped and the thrust is the closest
reachable. ``saturated`` says so, and the achieved vector is always the model's value at the
returned settings.

Units: forces [N], settings [deg], rpm [rpm], advance speed [m/s].
"""

from __future__ import annotations

import hashlib
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import RectBivariateSpline
from scipy.optimize import least_squares

from ccpp_cosim.linkage.settings import COLLECTIVE_MAX_DEG, CYCLIC_MAX_DEG
from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller.geometry import Rotor, underwater_ccpp
from ccpp_cosim.propeller.loads import revolution_averaged

RAD_S_PER_RPM = 2.0 * math.pi / 60.0
#: Grid of the map: collective [deg] and cyclic magnitude |C| [deg] (up to the corner 20√2).
COLLECTIVE_GRID_DEG = np.linspace(-COLLECTIVE_MAX_DEG, COLLECTIVE_MAX_DEG, 13)
CYCLIC_GRID_DEG = np.array([0.0, 3.0, 6.0, 10.0, 14.0, 18.0, 23.0, CYCLIC_MAX_DEG * math.sqrt(2)])
#: Relative force error [1] below which a map solve counts as reaching its demand.
REACHABLE_TOLERANCE = 1e-4
#: Bisection steps on the side-force scale of a saturated demand (resolution 2⁻⁸ ≈ 0.4 %).
BISECTION_STEPS = 8
#: A saturated side force is scaled to this fraction of the largest one reachable on the map.
SATURATION_MARGIN = 0.97
#: Bump when the map's content changes, so stale disk caches are ignored.
MAP_VERSION = 1


@dataclass(frozen=True)
class AllocationResult:
    """Settings ``collective_deg``, ``cyclic1_deg``, ``cyclic2_deg`` [deg], shaft speed ``rpm``;
    the achieved ``thrust``, ``force_y``, ``force_z`` [N] (the propeller model at those settings);
    ``saturated`` if the demand was out of reach; ``side_scale`` the fraction of the demanded side
    force that was kept (1 unless saturated)."""

    collective_deg: float
    cyclic1_deg: float
    cyclic2_deg: float
    rpm: float
    thrust: float
    force_y: float
    force_z: float
    saturated: bool
    side_scale: float


def _propeller_source_digest() -> str:
    """Digest of the propeller package's source: a changed model invalidates cached maps."""
    import ccpp_cosim.propeller as propeller
    digest = hashlib.sha256()
    for path in sorted(Path(propeller.__file__).parent.glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _cache_key(rotor: Rotor, v_axial: float, rpm_slices: np.ndarray) -> str:
    text = repr((MAP_VERSION, _propeller_source_digest(), repr(rotor), float(v_axial),
                 rpm_slices.tolist(), COLLECTIVE_GRID_DEG.tolist(), CYCLIC_GRID_DEG.tolist()))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


#: Tabulated load maps, by a hash of what they depend on (rebuilt when missing or unreadable).
ALLOCATION_CACHE = Path(tempfile.gettempdir()) / "ccpp_cosim-allocation"


class LoadMap:
    """Revolution-averaged thrust and side force over (collective, cyclic, rpm), interpolated.

    ``rotor`` the propeller; ``v_axial`` [m/s]; ``rpm_slices`` [rpm] the speeds tabulated.
    """

    _memory: dict[str, np.ndarray] = {}

    def __init__(self, rotor: Rotor, v_axial: float, rpm_slices: np.ndarray,
                 disk_cache: bool = True) -> None:
        self.rotor = rotor
        self.v_axial = v_axial
        self.rpm_slices = np.asarray(rpm_slices, dtype=float)
        key = _cache_key(rotor, v_axial, self.rpm_slices)
        table = self._memory.get(key)
        path = ALLOCATION_CACHE / f"{key}.npy"
        if table is None and disk_cache and path.is_file():
            try:
                table = np.load(path)
            except (OSError, ValueError):
                table = None
        if table is None or table.shape != self._shape():
            table = self._tabulate()
            if disk_cache:
                try:
                    path.parent.mkdir(exist_ok=True)
                    np.save(path, table)
                except OSError:
                    pass
        self._memory[key] = table
        self.table = table  # [slice, collective, |C|, (T, Re G, Im G)] / n² [N/rpm²]
        self._splines = [[RectBivariateSpline(COLLECTIVE_GRID_DEG, CYCLIC_GRID_DEG,
                                              table[s, :, :, q]) for q in range(3)]
                         for s in range(len(self.rpm_slices))]

    def _shape(self) -> tuple[int, ...]:
        return (len(self.rpm_slices), len(COLLECTIVE_GRID_DEG), len(CYCLIC_GRID_DEG), 3)

    def _tabulate(self) -> np.ndarray:
        table = np.zeros(self._shape())
        # Cyclic applied at 45° (θCyc1 = θCyc2 = |C|/√2) keeps the corner |C| = 20√2 inside the
        # ±20° ranges; a rotation by 45° is exact for the revolution average (n_azimuth % 8 == 0).
        phase = np.exp(1j * math.pi / 4)
        for s, rpm in enumerate(self.rpm_slices):
            omega = rpm * RAD_S_PER_RPM
            for i, collective in enumerate(COLLECTIVE_GRID_DEG):
                for j, magnitude in enumerate(CYCLIC_GRID_DEG):
                    c = magnitude / math.sqrt(2)
                    loads = revolution_averaged(self.rotor, omega, self.v_axial, collective, c, c)
                    side = complex(loads.force_y, loads.force_z) / phase
                    values = (loads.thrust, side.real, side.imag)
                    if not all(math.isfinite(v) for v in values):
                        raise ModelError(
                            f"propeller model gave non-finite loads {values} at collective "
                            f"{collective:.3g} deg, cyclic {magnitude:.3g} deg, {rpm:.4g} rpm")
                    table[s, i, j] = np.array(values) / rpm**2
        return table

    def coefficients(self, collective: float, magnitude: float, rpm: float) -> np.ndarray:
        """(T, Re G, Im G) / n² [N/rpm²] at one point, linear between rpm slices."""
        values = [np.array([spline.ev(collective, magnitude) for spline in row])
                  for row in self._splines]
        if len(values) == 1:
            return values[0]
        k = int(np.clip(np.searchsorted(self.rpm_slices, rpm) - 1, 0, len(values) - 2))
        w = (rpm - self.rpm_slices[k]) / (self.rpm_slices[k + 1] - self.rpm_slices[k])
        return (1 - w) * values[k] + w * values[k + 1]

    def forces(self, x: np.ndarray) -> np.ndarray:
        """x = (collective, cyclic1, cyclic2 [deg], rpm) → (T, F_y, F_z) [N]."""
        collective, c1, c2, rpm = x
        magnitude = math.hypot(c1, c2)
        t, g_re, g_im = self.coefficients(collective, magnitude, rpm) * rpm**2
        if magnitude < 1e-9:
            return np.array([t, 0.0, 0.0])
        side = complex(g_re, g_im) * complex(c1, c2) / magnitude
        return np.array([t, side.real, side.imag])


class ThrustAllocator:
    """Demanded force vector → settings and rpm; see the module docstring.

    ``rotor`` the propeller (default: the underwater CCPP preset); ``v_axial`` advance speed
    [m/s]; ``rpm_min``, ``rpm_max``, ``rpm_nominal`` [rpm]; ``refine`` refines on the model;
    ``refine_tolerance`` [1] relative accuracy of the refinement.
    """

    def __init__(self, rotor: Rotor | None = None, v_axial: float = 0.0, rpm_min: float = 200.0,
                 rpm_max: float = 700.0, rpm_nominal: float | None = None, refine: bool = True,
                 refine_tolerance: float = 2e-3, disk_cache: bool = True) -> None:
        if not (math.isfinite(v_axial)):
            raise ModelError(f"allocation_v_axial = {v_axial!r} m/s is not finite")
        if not (math.isfinite(rpm_min) and math.isfinite(rpm_max) and 0 < rpm_min < rpm_max):
            raise ModelError(f"allocation rpm range [{rpm_min!r}, {rpm_max!r}] rpm must satisfy "
                             "0 < min < max")
        nominal = 0.5 * (rpm_min + rpm_max) if rpm_nominal is None else rpm_nominal
        if not (math.isfinite(nominal) and rpm_min <= nominal <= rpm_max):
            raise ModelError(f"allocation_rpm_nominal = {nominal!r} rpm is outside "
                             f"[{rpm_min!r}, {rpm_max!r}]")
        self.rotor = rotor or underwater_ccpp()
        self.v_axial = float(v_axial)
        self.rpm_min, self.rpm_max, self.rpm_nominal = float(rpm_min), float(rpm_max), nominal
        self.refine = refine
        self.refine_tolerance = refine_tolerance
        slices = [nominal] if v_axial == 0.0 else list(np.linspace(rpm_min, rpm_max, 4))
        self.map = LoadMap(self.rotor, self.v_axial, np.array(slices), disk_cache)
        self._lower = np.array([-COLLECTIVE_MAX_DEG, -CYCLIC_MAX_DEG, -CYCLIC_MAX_DEG, rpm_min])
        self._upper = np.array([COLLECTIVE_MAX_DEG, CYCLIC_MAX_DEG, CYCLIC_MAX_DEG, rpm_max])
        self._last = np.array([0.0, 0.0, 0.0, nominal])

    # -- the model ------------------------------------------------------------------------------

    def model_forces(self, x: np.ndarray) -> np.ndarray:
        """The propeller model's (T, F_y, F_z) [N] at x = (collective, cyc1, cyc2 [deg], rpm)."""
        loads = revolution_averaged(self.rotor, x[3] * RAD_S_PER_RPM, self.v_axial,
                                    float(x[0]), float(x[1]), float(x[2]))
        return np.array([loads.thrust, loads.force_y, loads.force_z])

    # -- stage 2: the map solve -----------------------------------------------------------------

    def _scale(self, demand: np.ndarray) -> float:
        return max(float(np.linalg.norm(demand)), 1.0)

    def _map_solve(self, demand: np.ndarray, start: np.ndarray,
                   axial_only: bool = False) -> tuple[np.ndarray, float]:
        """Bounded least squares on the map, from ``start`` and, if that does not reach the
        demand, from a cold start; returns x and the relative force error [1]. ``axial_only``
        holds both cyclic settings at zero (a pure-thrust solve in collective and rpm)."""
        scale = self._scale(demand)
        free = np.array([0, 3]) if axial_only else np.arange(4)
        weight_rpm = 1e-3

        def full(z: np.ndarray) -> np.ndarray:
            x = np.zeros(4)
            x[free] = z
            return x

        def residual(z: np.ndarray) -> np.ndarray:
            x = full(z)
            force_error = (self.map.forces(x) - demand) / scale
            return np.append(force_error, weight_rpm * (x[3] - self.rpm_nominal) / self.rpm_nominal)

        lower, upper = self._lower[free], self._upper[free]
        x_scale = np.array([10.0, 10.0, 10.0, self.rpm_nominal])[free]
        best: tuple[np.ndarray, float] | None = None
        for x0 in (start, self._cold_start(demand)):
            sol = least_squares(residual, np.clip(x0[free], lower, upper), bounds=(lower, upper),
                                x_scale=x_scale, xtol=1e-10, ftol=1e-12, gtol=1e-12,
                                max_nfev=100)
            error = float(np.linalg.norm(sol.fun[:3]))
            if best is None or error < best[1] - 1e-9:
                best = (full(sol.x), error)
            if error < REACHABLE_TOLERANCE:
                break
        return best  # type: ignore[return-value]

    def _cold_start(self, demand: np.ndarray) -> np.ndarray:
        """Collective from the thrust at nominal rpm (1-D on the map); cyclic along the demand."""
        rpm = self.rpm_nominal
        thrusts = np.array([self.map.coefficients(c, 0.0, rpm)[0] * rpm**2
                            for c in COLLECTIVE_GRID_DEG])
        collective = float(np.interp(demand[0], thrusts, COLLECTIVE_GRID_DEG))
        gain = complex(*self.map.coefficients(collective, 10.0, rpm)[1:]) * rpm**2 / 10.0
        side = complex(demand[1], demand[2])
        cyclic = side / gain if abs(gain) > 1e-9 else 0j
        if abs(cyclic) > CYCLIC_MAX_DEG:
            cyclic *= CYCLIC_MAX_DEG / abs(cyclic)
        return np.array([collective, cyclic.real, cyclic.imag, rpm])

    # -- stage 3: refinement on the model -------------------------------------------------------

    def _refine(self, demand: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        scale = self._scale(demand)
        achieved = self.model_forces(x)
        for _ in range(6):
            if np.linalg.norm(achieved - demand) <= self.refine_tolerance * scale:
                break
            jac = np.empty((3, 3))
            base = self.map.forces(x)
            for k in range(3):
                dx = np.zeros(4)
                dx[k] = 1e-3
                jac[:, k] = (self.map.forces(x + dx) - base) / 1e-3
            try:
                step = np.linalg.lstsq(jac, demand - achieved, rcond=1e-8)[0]
            except np.linalg.LinAlgError:
                break
            for fraction in (1.0, 0.5, 0.25):  # damped: the map's Jacobian is approximate
                candidate = x.copy()
                candidate[:3] = np.clip(x[:3] + fraction * step, self._lower[:3],
                                        self._upper[:3])
                new = self.model_forces(candidate)
                if np.linalg.norm(new - demand) < np.linalg.norm(achieved - demand):
                    break
            else:
                break
            x, achieved = candidate, new
        return x, achieved

    # -- the whole ------------------------------------------------------------------------------

    def solve(self, thrust: float, force_y: float, force_z: float) -> AllocationResult:
        """Settings and rpm for the demanded (thrust, force_y, force_z) [N]."""
        for name, value in (("thrust_cmd", thrust), ("force_y_cmd", force_y),
                            ("force_z_cmd", force_z)):
            if not math.isfinite(value):
                raise ModelError(f"{name} = {value!r} N is not finite")
        demand = np.array([thrust, force_y, force_z], dtype=float)
        reachable = REACHABLE_TOLERANCE
        x, error = self._map_solve(demand, self._last)
        side_scale, saturated = 1.0, False
        if error > reachable:
            saturated = True
            axial_only = np.array([thrust, 0.0, 0.0])
            x_axial, error_axial = self._map_solve(axial_only, self._cold_start(axial_only),
                                                   axial_only=True)
            if error_axial > reachable:
                x, side_scale, demand = x_axial, 0.0, axial_only
            else:
                low, high, x_low = 0.0, 1.0, x_axial
                for _ in range(BISECTION_STEPS):
                    mid = 0.5 * (low + high)
                    trial = np.array([thrust, mid * force_y, mid * force_z])
                    x_mid, error_mid = self._map_solve(trial, x_low)
                    if error_mid <= reachable:
                        low, x_low = mid, x_mid
                    else:
                        high = mid
                # Just inside the map's boundary, so that the refinement on the model (whose
                # boundary differs from the map's by the interpolation error) can converge.
                side_scale = SATURATION_MARGIN * low
                demand = np.array([thrust, side_scale * force_y, side_scale * force_z])
                x, _ = self._map_solve(demand, x_low)
        if self.refine:
            x, achieved = self._refine(demand, x)
        else:
            achieved = self.model_forces(x)
        self._last = x.copy()
        return AllocationResult(float(x[0]), float(x[1]), float(x[2]), float(x[3]),
                                float(achieved[0]), float(achieved[1]), float(achieved[2]),
                                saturated, side_scale)
