"""Paper 000's starting motion: a swinging leg driven by five muscle groups.

The pelvis is fixed; the thigh turns about the hip and the shank-and-foot about the knee
(:class:`~condyle.limb.dynamics.TwoLinkLimb` with ``reference_rad = -pi/2``,
``relative_sign = -1``): ``theta1`` is hip flexion from the hanging thigh, ``theta2``
knee flexion, both in radians as in the paper's Tables 5-8. Every reading of the paper's
text is listed in ``docs/papers.md`` (paper 000); in short:

* muscle ``j`` pulls with ``F_j = f1_j(t) [k_j Fmax_j f2_j(theta1, theta2) + F0_j]``
  (eq. 15; never negative: a muscle cannot push), at a point fixed on one segment, along
  a direction fixed on that segment (the paper's "relative direction ... stays
  unchanged"); the reaction goes to the fixed pelvis;
* muscles 1 and 2 act on the thigh, 3-5 on the shank (Table 3 gives rho_1, rho_2 in the
  thigh frame and rho'_3..rho'_5 in the shank frame; eq. 14's sum to 3 is a typo);
* the "unit" vectors (sqrt 2, +-sqrt 2) are normalised to (1, +-1)/sqrt 2;
* body frames have their origin at the segment's centre of mass, y towards the proximal
  joint; the centres of mass are ``l_m1 = 0.247 m`` above the knee and ``l_m2 = 0.19 m``
  above the ankle (Table 1 measures from the distal point), so the knee is at (0, -0.247)
  in the thigh frame and at (0, 0.172) in the shank frame: the paper's
  ``rho_B = (0, 172) m`` is that 0.172 m, with the labels rho_B / rho'_B swapped;
* ``J_1``, ``J_2`` are about the centres of mass (0.118 kg m^2 is less than the thigh's
  m d^2 about the hip, so it cannot be the hip moment of inertia);
* the hinges are viscoelastic, ``M = k (theta - theta_neutral) + c theta'``, acting on
  both segments (equal and opposite), and a one-sided stop resists knee
  hyperextension (``theta2 < 0``); the paper gives no constants: they are identified
  against Tables 5-8 (:func:`identify_hinges`);
* the velocity tables are in rad/s (printed "rad/min"; the angle tables' differences
  agree with rad/s, see :func:`table_consistency`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from condyle.config import ConfigError
from condyle.limb.dynamics import TwoLinkLimb

__all__ = [
    "FORCE_FUNCTIONS",
    "PAPER000_TABLES",
    "Hinges",
    "LimbStudyError",
    "Muscle",
    "StartingMotion",
    "paper000_limb",
    "simulate",
]

# The study file and paper 000's setup: condyle.limb.starting_file; the identification
# of the hinge constants against Tables 5-8: condyle.limb.identify.


class LimbStudyError(ConfigError):
    """A malformed limb study file or parameter (the message names it)."""


HALF_PI = 0.5 * math.pi

#: Paper 000 eq. 17 (the second "f24" is f25).
FORCE_FUNCTIONS = {
    "f21": lambda t1, t2: math.sin(t1) * math.exp(t1 - HALF_PI),
    "f22": lambda t1, t2: math.sin(t1),
    "f23": lambda t1, t2: math.exp(t2 - HALF_PI),
    "f24": lambda t1, t2: (
        math.exp(t2 - HALF_PI) + math.exp(t1 - HALF_PI) * math.exp(t2 - HALF_PI)
    ),
    "f25": lambda t1, t2: math.exp(t1 - HALF_PI) * math.exp(t2 - HALF_PI),
    "one": lambda t1, t2: 1.0,
}

#: Paper 000 Tables 5-8 (velocities in rad/s; see the module docstring).
PAPER000_TABLES = {
    "time_s": np.round(np.arange(9) * 0.05, 10),
    "hip_angle_rad": np.array([0.00, 0.02, 0.06, 0.14, 0.24, 0.35, 0.50, 0.70, 0.91]),
    "hip_velocity_rad_s": np.array(
        [0.00, 0.65, 1.25, 1.75, 2.12, 2.65, 3.50, 4.25, 4.75]
    ),
    "knee_angle_rad": np.array([0.00, 0.05, 0.18, 0.37, 0.60, 0.76, 0.75, 0.57, 0.20]),
    "knee_velocity_rad_s": np.array(
        [0.00, 1.75, 3.42, 4.13, 4.18, 1.61, -2.11, -6.51, -9.91]
    ),
}
TABLE_NAMES = {
    "hip_angle_rad": "Table 5 (hip angle)",
    "hip_velocity_rad_s": "Table 6 (hip velocity)",
    "knee_angle_rad": "Table 7 (knee angle)",
    "knee_velocity_rad_s": "Table 8 (knee velocity)",
}


@dataclass(frozen=True, slots=True, kw_only=True)
class Muscle:
    """One muscle group: attachment point and direction in its segment's body frame (m),
    force law of eq. 15, and the time windows in which it is active (f1 = 1)."""

    name: str
    segment: str  # "thigh" or "shank"
    point_m: tuple[float, float]
    direction: tuple[float, float]
    k: float
    fmax_n: float
    f0_n: float
    force_function: str
    active_s: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if self.segment not in ("thigh", "shank"):
            raise LimbStudyError(
                f"muscle {self.name!r}: segment must be 'thigh' or 'shank'"
            )
        if self.force_function not in FORCE_FUNCTIONS:
            raise LimbStudyError(
                f"muscle {self.name!r}: force_function {self.force_function!r} is not one "
                f"of {sorted(FORCE_FUNCTIONS)}"
            )
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (2,) or not np.all(np.isfinite(d)) or np.hypot(*d) == 0:
            raise LimbStudyError(
                f"muscle {self.name!r}: direction must be a non-zero 2-vector"
            )
        p = np.asarray(self.point_m, dtype=float)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise LimbStudyError(
                f"muscle {self.name!r}: point_m must be a finite 2-vector"
            )
        if np.any(np.abs(p) > 1.0):
            raise LimbStudyError(
                f"muscle {self.name!r}: point_m {tuple(p)} is over 1 m from the segment's "
                "centre of mass: is it in mm? (metres expected)"
            )
        for v, nm in ((self.k, "k"), (self.fmax_n, "fmax_n"), (self.f0_n, "f0_n")):
            if not math.isfinite(v) or v < 0:
                raise LimbStudyError(
                    f"muscle {self.name!r}: {nm} must be finite and >= 0"
                )
        for w in self.active_s:
            if len(w) != 2 or not w[0] < w[1]:
                raise LimbStudyError(
                    f"muscle {self.name!r}: active windows are [start, end]"
                )

    @property
    def unit_direction(self) -> np.ndarray:
        d = np.asarray(self.direction, dtype=float)
        return d / np.hypot(*d)

    def activation(self, t: float) -> float:
        """f1(t): 1 inside an active window (start, end], else 0 (eq. 16)."""
        return 1.0 if any(a < t <= b + 1e-12 for a, b in self.active_s) else 0.0

    def force(self, t: float, theta1: float, theta2: float) -> float:
        """Eq. 15, never negative."""
        f1 = self.activation(t)
        if f1 == 0.0:
            return 0.0
        f2 = FORCE_FUNCTIONS[self.force_function](theta1, theta2)
        return max(0.0, f1 * (self.k * self.fmax_n * f2 + self.f0_n))


@dataclass(frozen=True, slots=True, kw_only=True)
class Hinges:
    """Viscoelastic hip and knee hinges and the knee hyperextension stop."""

    hip_stiffness_nm_per_rad: float = 0.0
    hip_damping_nms_per_rad: float = 0.0
    knee_stiffness_nm_per_rad: float = 0.0
    knee_damping_nms_per_rad: float = 0.0
    hip_neutral_rad: float = 0.0
    knee_neutral_rad: float = 0.0
    stop_stiffness_nm_per_rad: float = 500.0
    stop_damping_nms_per_rad: float = 5.0

    def __post_init__(self) -> None:
        for f in (
            "hip_stiffness_nm_per_rad",
            "hip_damping_nms_per_rad",
            "knee_stiffness_nm_per_rad",
            "knee_damping_nms_per_rad",
            "stop_stiffness_nm_per_rad",
            "stop_damping_nms_per_rad",
        ):
            v = getattr(self, f)
            if not math.isfinite(v) or v < 0:
                raise LimbStudyError(f"hinges: {f} must be finite and >= 0, got {v!r}")

    def torques(self, q, qd) -> tuple[float, float, float]:
        """(hip M0, knee M1, stop Mp): resisting torques (positive opposes +theta)."""
        m0 = self.hip_stiffness_nm_per_rad * (q[0] - self.hip_neutral_rad) + (
            self.hip_damping_nms_per_rad * qd[0]
        )
        m1 = self.knee_stiffness_nm_per_rad * (q[1] - self.knee_neutral_rad) + (
            self.knee_damping_nms_per_rad * qd[1]
        )
        mp = 0.0
        if q[1] < 0.0:  # hyperextension: pushes theta2 back up
            mp = self.stop_stiffness_nm_per_rad * q[
                1
            ] + self.stop_damping_nms_per_rad * min(qd[1], 0.0)
        return m0, m1, mp


@dataclass(frozen=True, slots=True, kw_only=True)
class StartingMotion:
    """A complete forward-dynamics setup (paper 000 by default)."""

    name: str = "starting_motion"
    limb: TwoLinkLimb
    muscles: tuple[Muscle, ...]
    hinges: Hinges = field(default_factory=Hinges)
    t_end_s: float = 0.4
    output_step_s: float = 0.01
    initial_angles_rad: tuple[float, float] = (0.0, 0.0)
    initial_velocities_rad_s: tuple[float, float] = (0.0, 0.0)
    identify: tuple[str, ...] = ()

    def switch_times(self) -> list[float]:
        ts = {0.0, self.t_end_s}
        for m in self.muscles:
            for a, b in m.active_s:
                ts.update(v for v in (a, b) if 0.0 < v < self.t_end_s)
        return sorted(ts)


def paper000_limb() -> TwoLinkLimb:
    """Table 2, with the centres of mass measured from the distal points (Table 1)."""
    l1, l2 = 0.48, 0.362
    return TwoLinkLimb(
        l1_m=l1,
        l2_m=l2,
        m1_kg=7.727,
        m2_kg=3.149,
        lc1_m=l1 - 0.247,
        lc2_m=l2 - 0.19,
        j1_kgm2=0.11794,
        j2_kgm2=0.0198,
        reference_rad=-HALF_PI,
        relative_sign=-1,
    )


# ------------------------------------------------------------------ simulation
def _rhs_factory(setup: StartingMotion):
    limb, hinges, muscles = setup.limb, setup.hinges, setup.muscles
    pts = [np.asarray(m.point_m, dtype=float) for m in muscles]
    dirs = [m.unit_direction for m in muscles]
    links = [1 if m.segment == "thigh" else 2 for m in muscles]

    def forces(t, q, qd):
        m0, m1, mp = hinges.torques(q, qd)
        gen = np.array([-m0, -m1 - mp])
        for mu, p, d, lk in zip(muscles, pts, dirs, links, strict=True):
            f = mu.force(t, q[0], q[1])
            if f == 0.0:
                continue
            xb, yb = limb.body_axes(q, lk)
            gen += limb.point_jacobian(q, lk, p).T @ (f * (d[0] * xb + d[1] * yb))
        return gen

    def rhs(t, y):
        q, qd = y[:2], y[2:]
        qdd = limb.accelerations(q, qd, forces(t, q, qd))
        return np.array([qd[0], qd[1], qdd[0], qdd[1]])

    return rhs, forces


def simulate(
    setup: StartingMotion, *, times_s=None, rtol: float = 1e-9, atol: float = 1e-11
):
    """Integrate the starting motion with ``scipy.integrate.solve_ivp`` (DOP853),
    restarting at every activation switch so that no step straddles a jump in the muscle
    forces. Returns a DataFrame with ``time_s, hip_angle_rad, hip_velocity_rad_s,
    knee_angle_rad, knee_velocity_rad_s`` and the hinge torques, muscle forces and knee
    joint force (the force from the thigh on the shank, its compressive part along the
    shank ``knee_compression_n``)."""
    import pandas as pd
    from scipy.integrate import solve_ivp

    rhs, _ = _rhs_factory(setup)
    if times_s is None:
        n = round(setup.t_end_s / setup.output_step_s)
        times_s = np.linspace(0.0, setup.t_end_s, n + 1)
    times_s = np.asarray(times_s, dtype=float)
    if (
        np.any(np.diff(times_s) <= 0)
        or times_s[0] < 0
        or times_s[-1] > setup.t_end_s + 1e-12
    ):
        raise LimbStudyError("output times must increase within [0, t_end_s]")
    y = np.array(
        [*setup.initial_angles_rad, *setup.initial_velocities_rad_s], dtype=float
    )
    if not np.all(np.isfinite(y)):
        raise LimbStudyError("initial angles and velocities must be finite")
    out = np.full((len(times_s), 4), np.nan)
    sw = setup.switch_times()
    if times_s[0] == 0.0:
        out[0] = y
    for a, b in itertools.pairwise(sw):
        sel = (times_s > a) & (times_s <= b)
        t_eval = np.unique(np.append(times_s[sel], b))
        sol = solve_ivp(
            rhs, (a, b), y, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol
        )
        if not sol.success or not np.all(np.isfinite(sol.y)):
            raise LimbStudyError(
                f"integration failed between {a:g} and {b:g} s: {sol.message}"
            )
        if sel.any():
            out[sel] = sol.y[:, np.searchsorted(t_eval, times_s[sel])].T
        y = sol.y[:, -1]
    df = pd.DataFrame(
        {
            "time_s": times_s,
            "hip_angle_rad": out[:, 0],
            "hip_velocity_rad_s": out[:, 2],
            "knee_angle_rad": out[:, 1],
            "knee_velocity_rad_s": out[:, 3],
        }
    )
    for k, v in _loads(setup, rhs, times_s, out).items():
        df[k] = v
    return df


def _loads(setup: StartingMotion, rhs, times_s, out) -> dict[str, list]:
    """Hinge torques, muscle forces and the knee joint force at each output time."""
    extra = {
        k: []
        for k in (
            "hip_torque_nm",
            "knee_torque_nm",
            "stop_torque_nm",
            "knee_force_x_n",
            "knee_force_y_n",
            "knee_compression_n",
        )
    }
    for m in setup.muscles:
        extra[f"muscle_{_slug(m.name)}_n"] = []
    limb = setup.limb
    for i, t in enumerate(times_s):
        q, qd = out[i, :2], out[i, 2:]
        m0, m1, mp = setup.hinges.torques(q, qd)
        extra["hip_torque_nm"].append(-m0)
        extra["knee_torque_nm"].append(-m1)
        extra["stop_torque_nm"].append(-mp)
        qdd = rhs(t, out[i])[2:]
        f_shank = np.zeros(2)
        for m in setup.muscles:
            f = m.force(t, q[0], q[1])
            extra[f"muscle_{_slug(m.name)}_n"].append(f)
            if m.segment == "shank" and f > 0:
                xb, yb = limb.body_axes(q, 2)
                d = m.unit_direction
                f_shank += f * (d[0] * xb + d[1] * yb)
        # Newton on the shank: m2 a2 = N + muscle forces + weight
        a2 = limb.com_acceleration(q, qd, qdd, 2)
        n = limb.m2_kg * a2 - f_shank - np.array([0.0, -limb.m2_kg * limb.g_m_s2])
        _, yb2 = limb.body_axes(q, 2)
        extra["knee_force_x_n"].append(n[0])
        extra["knee_force_y_n"].append(n[1])
        # compression: the femur pushes the tibia distally (against y_b of the shank)
        # the part of N along the shank that presses the tibia distally: what the
        # condyle contacts carry (muscles crossing the knee load it through N)
        extra["knee_compression_n"].append(-(n @ yb2))
    return extra


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")
