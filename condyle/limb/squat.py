"""Paper 002's squat: corrected two-link equations, inverse dynamics and knee stress.

The leg in a squat is a two-link chain standing on the ground: link 1 the shank from the
ankle (angle ``theta1`` from the horizontal), link 2 the thigh from the knee (``theta2``
counter-clockwise relative to the shank, i.e. the knee flexion), the upper body carried at
the hip (:class:`~condyle.limb.dynamics.TwoLinkLimb` with ``reference_rad = 0``,
``relative_sign = +1`` and a tip mass). The corrected equations are those of
:mod:`condyle.limb.dynamics`; paper 002's printed ones and their errors are listed in
``docs/papers.md`` and checked in the tests against a symbolic derivation.

Squat motion
    Knee flexion ``alpha(t)`` prescribes the pose with the hip kept above the ankle (the
    body's weight over the feet): ``l1 cos theta1 + l2 cos(theta1 + alpha) = 0``, so
    ``theta1 = atan2(l1 + l2 cos alpha, l2 sin alpha)``, ``theta2 = alpha``; the
    velocities and accelerations follow by the chain rule with closed-form derivatives.

Quasi-static knee force model (per leg; documented choices, with sources)
    * Segment masses, centre-of-mass positions and radii of gyration as fractions of body
      mass and segment length from Winter (2009, *Biomechanics and Motor Control of Human
      Movement*, 4th ed., Table 4.1): thigh 0.100 M (COM 0.433 from the hip, radius of
      gyration 0.323), leg 0.0465 M (COM 0.433 from the knee, 0.302); head-arms-trunk
      0.678 M, half carried by each hip; segment lengths 0.245 H (thigh) and 0.246 H
      (leg) of body height H (Winter, after Drillis and Contini). The feet stay on the
      ground and are not part of the chain.
    * Inverse dynamics gives the knee moment ``tau_knee`` and the intersegmental force at
      the knee. The extensor moment is carried by the patellar tendon at a moment arm
      ``d_pt`` (default 0.045 m, a representative adult value of the 4-5 cm range
      reported, e.g., by Herzog and Read 1993, J Anat 182:213), pulling along the tibia.
    * Tibiofemoral compressive force = the intersegmental force along the tibial axis +
      the patellar tendon force (ligament forces, co-contraction and the tendon's angle to
      the tibia are ignored).
    * Contact stress = force / contact area (paper 002 uses a "critical contact area" of
      40 mm^2 at every angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from condyle.io import names_file
from condyle.limb.dynamics import TwoLinkLimb

__all__ = [
    "PAPER002_TABLE1",
    "SquatSubject",
    "squat_inverse_dynamics",
    "squat_pose",
    "table1_comparison",
]

#: Paper 002 Table 1: squat angle (deg), force (N), contact area (mm^2), stress (MPa).
PAPER002_TABLE1 = {
    "squat_angle_deg": np.array([0.0, 30.0, 60.0, 90.0]),
    "force_n": np.array([942.4, 1438.8, 1639.0, 1945.0]),
    "area_mm2": np.array([40.0, 40.0, 40.0, 40.0]),
    "stress_mpa": np.array([23.56, 35.97, 68.54, 95.19]),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class SquatSubject:
    """Body size and the knee model's constants (module docstring)."""

    body_mass_kg: float = 75.0
    height_m: float = 1.75
    patellar_moment_arm_m: float = 0.045
    contact_area_mm2: float = 40.0
    g_m_s2: float = 9.81

    def __post_init__(self) -> None:
        for f in (
            "body_mass_kg",
            "height_m",
            "patellar_moment_arm_m",
            "contact_area_mm2",
            "g_m_s2",
        ):
            v = getattr(self, f)
            if not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"squat: {f} must be a positive number, got {v!r}")
        if (
            self.body_mass_kg > 500.0
            or self.g_m_s2 > 100.0
            or self.contact_area_mm2 > 1e5
        ):
            raise ValueError(
                "squat: body_mass_kg (<= 500), g_m_s2 (<= 100) and contact_area_mm2 "
                f"(<= 1e5) out of range: {self.body_mass_kg!r}, {self.g_m_s2!r}, "
                f"{self.contact_area_mm2!r}"
            )
        if self.height_m > 3.0:
            raise ValueError(f"squat: height_m = {self.height_m} is not in metres")
        if self.patellar_moment_arm_m > 0.2:
            raise ValueError(
                f"squat: patellar_moment_arm_m = {self.patellar_moment_arm_m} is not in metres"
            )

    def limb(self) -> TwoLinkLimb:
        """Per-leg chain: shank from the ankle, thigh with half the upper body at the hip."""
        m, h = self.body_mass_kg, self.height_m
        ls, lt = 0.246 * h, 0.245 * h
        ms, mt = 0.0465 * m, 0.100 * m
        base = TwoLinkLimb(
            l1_m=ls,
            l2_m=lt,
            m1_kg=ms,
            m2_kg=mt,
            lc1_m=(1.0 - 0.433) * ls,  # 0.433 of the leg from the knee (proximal)
            lc2_m=(1.0 - 0.433) * lt,  # 0.433 of the thigh from the hip (proximal)
            j1_kgm2=ms * (0.302 * ls) ** 2,
            j2_kgm2=mt * (0.323 * lt) ** 2,
            reference_rad=0.0,
            relative_sign=1,
            g_m_s2=self.g_m_s2,
        )
        return base.with_tip_mass(0.5 * 0.678 * m)


def squat_pose(alpha_rad, l1_m: float, l2_m: float):
    """(theta1, dtheta1/dalpha, d2theta1/dalpha2) with the hip above the ankle."""
    a = np.asarray(alpha_rad, dtype=float)
    n = l1_m + l2_m * np.cos(a)
    d = l2_m * np.sin(a)
    th1 = np.arctan2(n, d)
    big_l = l1_m**2 + l2_m**2 + 2.0 * l1_m * l2_m * np.cos(a)
    d1 = -l2_m * (l2_m + l1_m * np.cos(a)) / big_l
    d2 = l1_m * l2_m * (l1_m**2 - l2_m**2) * np.sin(a) / big_l**2
    return th1, d1, d2


def squat_inverse_dynamics(
    subject: SquatSubject, time_s, alpha_rad, alpha_dot=None, alpha_ddot=None
):
    """Joint torques and knee forces along a prescribed squat (per leg).

    ``alpha_rad`` is knee flexion against ``time_s``; its derivatives are taken from a
    cubic spline unless given. Returns a DataFrame: ``time_s, squat_angle_deg,
    ankle_torque_nm, knee_torque_nm`` (on the thigh, positive along flexion),
    ``knee_extensor_moment_nm``, ``patellar_tendon_force_n``,
    ``tibiofemoral_force_n``, ``contact_stress_mpa``.
    """
    import pandas as pd

    t = np.asarray(time_s, dtype=float)
    a = np.asarray(alpha_rad, dtype=float)
    if t.shape != a.shape or t.ndim != 1 or len(t) < 2:
        raise ValueError("squat: time_s and alpha_rad must be 1-D arrays of equal length")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
        raise ValueError("squat: time_s and alpha_rad must be finite")
    if np.any(a < -1e-9) or np.any(a > math.radians(150)):
        raise ValueError("squat: knee flexion must be within 0..150 deg (radians given)")
    if alpha_dot is None or alpha_ddot is None:
        from scipy.interpolate import CubicSpline

        sp = CubicSpline(t, a)
        alpha_dot, alpha_ddot = sp(t, 1), sp(t, 2)
    limb = subject.limb()
    th1, d1, d2 = squat_pose(a, limb.l1_m, limb.l2_m)
    rows = []
    for i in range(len(t)):
        q = np.array([th1[i], a[i]])
        qd = np.array([d1[i] * alpha_dot[i], alpha_dot[i]])
        qdd = np.array([d2[i] * alpha_dot[i] ** 2 + d1[i] * alpha_ddot[i], alpha_ddot[i]])
        tau = limb.generalised_forces(q, qd, qdd)
        # intersegmental force from the shank on the thigh (Newton on the thigh + HAT)
        acc = limb.com_acceleration(q, qd, qdd, 2)
        r_on_thigh = limb.m2_kg * (acc - np.array([0.0, -limb.g_m_s2]))
        u1 = np.array([math.cos(q[0]), math.sin(q[0])])  # ankle -> knee
        axial = float(r_on_thigh @ u1)
        # tau_knee < 0 here: the thigh would fold (flex) and the extensors hold it
        ext = max(0.0, -float(tau[1]))
        f_pt = ext / subject.patellar_moment_arm_m
        f_tf = axial + f_pt
        rows.append(
            {
                "time_s": t[i],
                "squat_angle_deg": math.degrees(a[i]),
                "ankle_torque_nm": float(tau[0]),
                "knee_torque_nm": float(tau[1]),
                "knee_extensor_moment_nm": ext,
                "patellar_tendon_force_n": f_pt,
                "tibiofemoral_force_n": f_tf,
                "contact_stress_mpa": f_tf / subject.contact_area_mm2,
            }
        )
    return pd.DataFrame(rows)


def quasi_static(subject: SquatSubject, angles_deg):
    """The force model at rest at each squat angle (velocities and accelerations 0)."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    t = np.arange(len(a), dtype=float)
    return squat_inverse_dynamics(subject, t, a, np.zeros_like(a), np.zeros_like(a))


def table1_comparison(subject: SquatSubject | None = None):
    """Paper 002 Table 1 row by row: its own arithmetic (stress = force / area) and this
    model's quasi-static force at each angle."""
    import pandas as pd

    tab = PAPER002_TABLE1
    subject = subject or SquatSubject()
    qs = quasi_static(subject, tab["squat_angle_deg"])
    f_over_a = tab["force_n"] / tab["area_mm2"]
    consistent = np.abs(f_over_a - tab["stress_mpa"]) <= 0.005 + 1e-9
    model_f = qs["tibiofemoral_force_n"].to_numpy()
    return pd.DataFrame(
        {
            "squat_angle_deg": tab["squat_angle_deg"],
            "paper_force_n": tab["force_n"],
            "paper_area_mm2": tab["area_mm2"],
            "paper_stress_mpa": tab["stress_mpa"],
            "force_over_area_mpa": f_over_a,
            "arithmetic_consistent": consistent,
            "force_implied_by_stress_n": tab["stress_mpa"] * tab["area_mm2"],
            "area_implied_by_stress_mm2": tab["force_n"] / tab["stress_mpa"],
            "paper_force_over_standing": tab["force_n"] / tab["force_n"][0],
            "model_force_n": model_f,
            "model_stress_mpa": model_f / subject.contact_area_mm2,
            "model_force_over_standing": model_f / model_f[0],
        }
    )


# ------------------------------------------------------------------ study files
_SUBJECT_KEYS = set(SquatSubject.__dataclass_fields__)
_MOTION_KEYS = {"max_angle_deg", "duration_s", "frames", "profile"}


def squat_motion(
    max_angle_deg: float = 90.0,
    duration_s: float = 2.0,
    frames: int = 201,
    profile: str = "descent",
):
    """A smooth squat: ``alpha = max (1 - cos(pi t / T)) / 2`` (``"descent"``, standing to
    the lowest point) or ``max (1 - cos(2 pi t / T)) / 2`` (``"cycle"``, down and up);
    zero velocity at the ends. Returns (time_s, alpha, alpha', alpha'')."""
    from condyle.config import integer, number

    number(max_angle_deg, "squat", "max_angle_deg", low=0.0, low_open=True, high=150.0)
    number(duration_s, "squat", "duration_s", low=0.01, high=3600.0)
    frames = integer(frames, "squat", "frames", low=3, high=1_000_000)
    if profile not in ("descent", "cycle"):
        raise ValueError(f"squat: profile must be 'descent' or 'cycle', got {profile!r}")
    t = np.linspace(0.0, duration_s, int(frames))
    w = (math.pi if profile == "descent" else 2.0 * math.pi) / duration_s
    amp = 0.5 * math.radians(max_angle_deg)
    return (
        t,
        amp * (1 - np.cos(w * t)),
        amp * w * np.sin(w * t),
        amp * w * w * np.cos(w * t),
    )


@names_file
def load_squat(path):
    """Read a squat study file (``studies/squat.toml``): returns (name, subject, motion)."""
    from pathlib import Path

    from condyle.io import read_toml
    from condyle.limb.starting import LimbStudyError

    p = Path(path)
    d = read_toml(p, "squat study file", missing=LimbStudyError, malformed=LimbStudyError)
    from condyle.config import check_keys

    check_keys(d, {"name", "subject", "motion"}, str(p), error=LimbStudyError)
    sub, mot = d.get("subject", {}), d.get("motion", {})
    for where, t, allowed in (
        ("[subject]", sub, _SUBJECT_KEYS),
        ("[motion]", mot, _MOTION_KEYS),
    ):
        if not isinstance(t, dict):
            raise LimbStudyError(f"{p}: {where} must be a table")
        check_keys(t, allowed, f"{p}: {where}", error=LimbStudyError)
    try:
        subject = SquatSubject(**sub)
        squat_motion(**mot)
    except (TypeError, ValueError) as exc:
        raise LimbStudyError(f"{p}: {exc}") from None
    return str(d.get("name", p.stem)), subject, mot
