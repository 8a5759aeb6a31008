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
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from condyle.config import ConfigError, check_keys, number
from condyle.limb.dynamics import TwoLinkLimb

__all__ = [
    "FORCE_FUNCTIONS",
    "PAPER000_TABLES",
    "Hinges",
    "LimbStudyError",
    "Muscle",
    "StartingMotion",
    "identify_hinges",
    "load_starting_motion",
    "simulate",
    "table_consistency",
    "table_errors",
]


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
    for k, v in extra.items():
        df[k] = v
    return df


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")


# ------------------------------------------------------------- paper setup, I/O
def paper000_muscles() -> tuple[Muscle, ...]:
    """Tables 3 and 4 with eqs. 16 and 17 (interpretations in the module docstring)."""
    r2 = math.sqrt(2.0)
    return (
        Muscle(
            name="1 hip flexor",
            segment="thigh",
            point_m=(0.0, 0.15),
            direction=(r2, r2),
            k=0.5,
            fmax_n=4680.0,
            f0_n=200.0,
            force_function="f21",
            active_s=((0.0, 0.4),),
        ),
        Muscle(
            name="2 hip",
            segment="thigh",
            point_m=(-0.062, 0.13),
            direction=(r2, -r2),
            k=0.5,
            fmax_n=1050.0,
            f0_n=100.0,
            force_function="f22",
            active_s=(),
        ),
        Muscle(
            name="3 knee extensor",
            segment="shank",
            point_m=(0.081, 0.142),
            direction=(0.0, 1.0),
            k=0.1,
            fmax_n=4500.0,
            f0_n=20.0,
            force_function="f23",
            active_s=((0.2, 0.4),),
        ),
        Muscle(
            name="4 knee flexor, anterior",
            segment="shank",
            point_m=(0.06, 0.033),
            direction=(0.0, -1.0),
            k=0.1,
            fmax_n=1500.0,
            f0_n=20.0,
            force_function="f24",
            active_s=((0.2, 0.4),),
        ),
        Muscle(
            name="5 knee flexor, posterior",
            segment="shank",
            point_m=(-0.061, 0.12),
            direction=(0.0, 1.0),
            k=0.2,
            fmax_n=500.0,
            f0_n=20.0,
            force_function="f25",
            active_s=((0.2, 0.4),),
        ),
    )


def paper000_setup(hinges: Hinges | None = None) -> StartingMotion:
    """Paper 000's starting motion with the given (default: no) hinge constants."""
    return StartingMotion(
        limb=paper000_limb(), muscles=paper000_muscles(), hinges=hinges or Hinges()
    )


_LIMB_KEYS = {
    "l1_m",
    "l2_m",
    "m1_kg",
    "m2_kg",
    "j1_kgm2",
    "j2_kgm2",
    "com_from_distal_m",
    "g_m_s2",
}
_HINGE_KEYS = set(Hinges.__dataclass_fields__) | {"identify", "velocity_weight_s"}
_SIM_KEYS = {"t_end_s", "output_step_s", "initial_angles_rad", "initial_velocities_rad_s"}
_MUSCLE_KEYS = {
    "name",
    "segment",
    "point_m",
    "direction",
    "k",
    "fmax_n",
    "f0_n",
    "force_function",
    "active_s",
}
IDENTIFIABLE = (
    "hip_stiffness_nm_per_rad",
    "hip_damping_nms_per_rad",
    "knee_stiffness_nm_per_rad",
    "knee_damping_nms_per_rad",
    "hip_neutral_rad",
    "knee_neutral_rad",
)


def _check_keys(where: str, d: dict, allowed: set) -> None:
    if not isinstance(d, dict):
        raise LimbStudyError(f"{where} must be a table")
    check_keys(d, allowed, where, error=LimbStudyError)


def _num(where: str, v) -> float:
    return number(v, where, error=LimbStudyError)


def _pair(where: str, v) -> tuple[float, float]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise LimbStudyError(f"{where} must be a list of two numbers, got {v!r}")
    return _num(where, v[0]), _num(where, v[1])


def starting_motion_from_dict(
    d: dict, *, src: str = "study"
) -> tuple[StartingMotion, dict]:
    """Build a setup from a parsed study file; returns (setup, identification options)."""
    _check_keys(src, d, {"name", "limb", "hinges", "simulation", "muscles"})
    for key in ("limb", "muscles"):
        if key not in d:
            raise LimbStudyError(
                f"{src}: missing [{key}]"
                if key == "limb"
                else f"{src}: missing [[muscles]]"
            )
    lt = d["limb"]
    _check_keys(f"{src} [limb]", lt, _LIMB_KEYS)
    need = sorted(_LIMB_KEYS - {"g_m_s2"} - set(lt))
    if need:
        raise LimbStudyError(f"{src} [limb]: missing {need}")
    vals = {
        k: _num(f"{src} [limb] {k}", lt[k])
        for k in _LIMB_KEYS - {"com_from_distal_m"}
        if k in lt
    }
    cd = _pair(f"{src} [limb] com_from_distal_m", lt["com_from_distal_m"])
    if vals["l1_m"] > 5 or vals["l2_m"] > 5:
        raise LimbStudyError(
            f"{src} [limb]: segment lengths {vals['l1_m']}, {vals['l2_m']} are not "
            "metres (mm given?)"
        )
    try:
        limb = TwoLinkLimb(
            l1_m=vals["l1_m"],
            l2_m=vals["l2_m"],
            m1_kg=vals["m1_kg"],
            m2_kg=vals["m2_kg"],
            lc1_m=vals["l1_m"] - cd[0],
            lc2_m=vals["l2_m"] - cd[1],
            j1_kgm2=vals["j1_kgm2"],
            j2_kgm2=vals["j2_kgm2"],
            reference_rad=-HALF_PI,
            relative_sign=-1,
            g_m_s2=vals.get("g_m_s2", 9.81),
        )
    except ValueError as exc:
        raise LimbStudyError(f"{src} [limb]: {exc}") from None
    ht = dict(d.get("hinges", {}))
    _check_keys(f"{src} [hinges]", ht, _HINGE_KEYS)
    ident = ht.pop("identify", [])
    vw = _num(f"{src} [hinges] velocity_weight_s", ht.pop("velocity_weight_s", 0.05))
    bad = [p for p in ident if p not in IDENTIFIABLE]
    if bad:
        raise LimbStudyError(f"{src} [hinges] identify: {bad} not among {IDENTIFIABLE}")
    hinges = Hinges(**{k: _num(f"{src} [hinges] {k}", v) for k, v in ht.items()})
    muscles = []
    if not isinstance(d["muscles"], list) or not d["muscles"]:
        raise LimbStudyError(f"{src}: [[muscles]] must be a non-empty array of tables")
    for i, m in enumerate(d["muscles"]):
        where = f"{src} [[muscles]] #{i + 1}"
        _check_keys(where, m, _MUSCLE_KEYS)
        miss = sorted(_MUSCLE_KEYS - set(m))
        if miss:
            raise LimbStudyError(f"{where}: missing {miss}")
        muscles.append(
            Muscle(
                name=str(m["name"]),
                segment=str(m["segment"]),
                point_m=_pair(f"{where} point_m", m["point_m"]),
                direction=_pair(f"{where} direction", m["direction"]),
                k=_num(f"{where} k", m["k"]),
                fmax_n=_num(f"{where} fmax_n", m["fmax_n"]),
                f0_n=_num(f"{where} f0_n", m["f0_n"]),
                force_function=str(m["force_function"]),
                active_s=tuple(_pair(f"{where} active_s", w) for w in m["active_s"]),
            )
        )
    st = dict(d.get("simulation", {}))
    _check_keys(f"{src} [simulation]", st, _SIM_KEYS)
    t_end = _num(f"{src} [simulation] t_end_s", st.get("t_end_s", 0.4))
    step = _num(f"{src} [simulation] output_step_s", st.get("output_step_s", 0.01))
    if not (0 < step <= t_end):
        raise LimbStudyError(f"{src} [simulation]: need 0 < output_step_s <= t_end_s")
    setup = StartingMotion(
        name=str(d.get("name", "starting_motion")),
        limb=limb,
        muscles=tuple(muscles),
        hinges=hinges,
        t_end_s=t_end,
        output_step_s=step,
        initial_angles_rad=_pair(
            f"{src} [simulation] initial_angles_rad",
            st.get("initial_angles_rad", [0.0, 0.0]),
        ),
        initial_velocities_rad_s=_pair(
            f"{src} [simulation] initial_velocities_rad_s",
            st.get("initial_velocities_rad_s", [0.0, 0.0]),
        ),
        identify=tuple(ident),
    )
    return setup, {"parameters": tuple(ident), "velocity_weight_s": vw}


def load_starting_motion(path: str | Path) -> tuple[StartingMotion, dict]:
    """Read a starting-motion study file (``studies/starting_motion.toml``)."""
    from condyle.io import read_toml

    p = Path(path)
    d = read_toml(p, "limb study file", missing=LimbStudyError, malformed=LimbStudyError)
    return starting_motion_from_dict(d, src=str(p))


# ------------------------------------------------------------ identification
@dataclass(frozen=True, slots=True)
class Identification:
    """Result of :func:`identify_hinges`."""

    setup: StartingMotion
    parameters: dict
    stderr: dict
    rms: dict  # per table
    max_abs: dict
    success: bool
    message: str
    n_simulations: int


def _table_residuals(df, tables, velocity_weight_s):
    r = []
    for k in ("hip_angle_rad", "knee_angle_rad"):
        r.append(df[k].to_numpy() - tables[k])
    for k in ("hip_velocity_rad_s", "knee_velocity_rad_s"):
        r.append(velocity_weight_s * (df[k].to_numpy() - tables[k]))
    return np.concatenate(r)


def identify_hinges(
    setup: StartingMotion,
    parameters=(
        "hip_stiffness_nm_per_rad",
        "hip_damping_nms_per_rad",
        "knee_stiffness_nm_per_rad",
        "knee_damping_nms_per_rad",
    ),
    *,
    tables=None,
    velocity_weight_s: float = 0.05,
) -> Identification:
    """Least-squares hinge constants against Tables 5-8.

    The residual vector is the angle errors (rad) of Tables 5 and 7 and the velocity
    errors of Tables 6 and 8 times ``velocity_weight_s`` (0.05 s, the tables' spacing:
    a velocity error over one interval is an angle error). Stiffness and damping are
    bounded below by 0. Reports the RMS and maximum error against each table.
    """
    from scipy.optimize import least_squares

    tables = tables or PAPER000_TABLES
    names = tuple(parameters)
    bad = [p for p in names if p not in IDENTIFIABLE]
    if bad:
        raise LimbStudyError(f"identify_hinges: {bad} not among {IDENTIFIABLE}")
    t = np.asarray(tables["time_s"], dtype=float)
    n_sim = [0]

    def with_x(x):
        return replace(
            setup,
            hinges=replace(setup.hinges, **dict(zip(names, map(float, x), strict=True))),
        )

    def fun(x):
        n_sim[0] += 1
        try:
            df = simulate(with_x(x), times_s=t, rtol=1e-8, atol=1e-10)
        except LimbStudyError:
            return np.full(4 * len(t), 10.0)
        return _table_residuals(df, tables, velocity_weight_s)

    x0 = np.array([getattr(setup.hinges, n) for n in names], dtype=float)
    lo = np.array([-np.inf if n.endswith("neutral_rad") else 0.0 for n in names])
    x0 = np.maximum(x0, lo)
    scale = np.array(
        [10.0 if "stiffness" in n else (0.5 if "damping" in n else 0.1) for n in names]
    )
    sol = least_squares(
        fun,
        x0,
        bounds=(lo, np.full(len(names), np.inf)),
        x_scale=scale,
        diff_step=1e-4,
        xtol=1e-10,
        ftol=1e-12,
        max_nfev=200,
    )
    best = with_x(sol.x)
    errs = table_errors(best, tables)
    rms = {k: v["rms"] for k, v in errs.items()}
    mx = {k: v["max_abs"] for k, v in errs.items()}
    jac = sol.jac
    dof = max(1, len(sol.fun) - len(names))
    s2 = float(sol.fun @ sol.fun) / dof
    free = sol.active_mask == 0
    se = np.full(len(names), np.nan)
    if free.any():
        jf = jac[:, free]
        try:
            se[free] = np.sqrt(np.diag(s2 * np.linalg.inv(jf.T @ jf)))
        except np.linalg.LinAlgError:
            pass
    return Identification(
        setup=best,
        parameters=dict(zip(names, map(float, sol.x), strict=True)),
        stderr=dict(zip(names, map(float, se), strict=True)),
        rms=rms,
        max_abs=mx,
        success=bool(sol.success),
        message=str(sol.message),
        n_simulations=n_sim[0],
    )


def table_consistency(tables=None) -> dict:
    """Do the velocity tables agree with the derivative of the angle tables?

    Differentiates each angle table by central differences (one-sided at the ends) and
    by the derivative of a cubic spline through it, and returns, for hip and knee, the
    RMS and maximum differences from the printed velocities (rad/s), and the ratio of
    the printed velocities to the differentiated ones (a units check: 1 for rad/s,
    1/60 would mean rad/min).
    """
    from scipy.interpolate import CubicSpline

    tables = tables or PAPER000_TABLES
    t = np.asarray(tables["time_s"], dtype=float)
    out = {}
    for joint in ("hip", "knee"):
        ang = np.asarray(tables[f"{joint}_angle_rad"], dtype=float)
        vel = np.asarray(tables[f"{joint}_velocity_rad_s"], dtype=float)
        fd = np.gradient(ang, t)
        sp = CubicSpline(t, ang, bc_type="natural")(t, 1)
        ratio = float(np.sum(vel * fd) / np.sum(fd * fd))
        out[joint] = {
            "finite_difference_rad_s": fd,
            "spline_rad_s": sp,
            "rms_vs_finite_difference_rad_s": float(np.sqrt(np.mean((vel - fd) ** 2))),
            "max_vs_finite_difference_rad_s": float(np.max(np.abs(vel - fd))),
            "rms_vs_spline_rad_s": float(np.sqrt(np.mean((vel - sp) ** 2))),
            "scale_printed_over_derivative": ratio,
        }
    return out


def table_errors(setup: StartingMotion, tables: dict | None = None) -> dict:
    """RMS and largest error of a simulation against paper 000's Tables 5-8 (or the
    given ``tables``), per table: ``{key: {"rms": ..., "max_abs": ...}}`` (rad, rad/s)."""
    tables = PAPER000_TABLES if tables is None else tables
    df = simulate(setup, times_s=tables["time_s"])
    out = {}
    for k in TABLE_NAMES:
        e = df[k].to_numpy() - tables[k]
        out[k] = {
            "rms": float(np.sqrt(np.mean(e**2))),
            "max_abs": float(np.max(np.abs(e))),
        }
    return out
