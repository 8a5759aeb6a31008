"""A loaded squat of the ligament knee: the quadriceps force that balances the body's
weight at every frame (:func:`solve_squat`).

The posture is that of paper 002's squat (:mod:`condyle.limb.squat`): quasi-static,
the hip kept above the ankle, so the ground reaction on each leg, ``body_weight_n /
legs``, acts along the line from the ankle to the hip. Here it acts on the tibia at
the ankle centre, ``ankle_mm`` in the tibial frame, pointing at the hip centre,
``hip_mm`` in the femoral frame, at each frame's flexion. Its moment about the knee
flexes it; the quadriceps (the patella's lines, :class:`condyle.model.patella.Patella`)
hold it. Feet, trunk and the other muscles are left out: the knee's only active
extensor is the quadriceps, and no hamstrings co-contract.

At imposed flexion ``alpha`` the solver balances the five secondary coordinates ``q``
(and the patella, condensed). The flexion moment is left over: with ``V`` the knee's
potential (ligaments, contacts, the patella at its equilibrium, and the quadriceps'
constant tension ``F_q`` times its path length), the moment the knee needs about the
flexion axis is, by the envelope theorem (``q`` and the patella are at equilibrium),

    R(alpha; F_q) = dV/dalpha (q held) - M_ext,

where ``M_ext`` is the ground reaction's moment in the flexion direction (the
derivative of its virtual work, the force held fixed in the femoral frame while the
tibia turns). The squat's frame is balanced when ``R = 0``. ``dV/dalpha`` is the
central difference of the compiled potential (step ``2e-5`` rad) at the solved pose;
the ground reaction's part is exact.

``F_q`` is found per frame by Newton iterations on ``R``: each iteration solves the
whole flexion path with the quadriceps force a table of the frames' current values
(:attr:`Patella.quadriceps_table`, linear between the frames), then steps ``F_q`` by
``-R / (dR/dF_q)``: a secant slope from the last two iterations where ``F_q`` moved by
more than a newton, else the partial slope at the solved pose (the quadriceps'
effective moment arm), never below ``MIN_ARM_MM``. The first forces are the moment
over ``START_ARM_MM``. A frame whose path fails after a step backs off halfway to its
last converged force. Where the first guess's path fails (a quadriceps too weak or
too strong for the step from the last frame: the knee buckles and its path folds),
the squat is first balanced at a lighter weight (halved until it holds) and the
weight then climbed by ``LADDER_RATIO`` per rung, each rung started from the last
one's forces scaled by the weight.

The iterations run on a grid of at most ``GRID_DEG`` between frames (with the frames
asked for among its knots), so that the quadriceps table and the ground reaction
change smoothly along the path; the result holds the frames asked for. ``F_q`` stays
at or above ``MIN_TONE_N`` (a tone that seats the patella; with none the patella has
no equilibrium): a frame whose knee extends with the quadriceps at that tone (the
load's line in front of the knee) ends there with ``R > 0`` (it would need a flexor),
and is reported as not balanced.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from condyle._numba import kernels
from condyle._typing import FloatArray
from condyle.geometry.frames import jcs_rotation, side_sign
from condyle.model import JointLoad, KneeModel
from condyle.model.loads import LoadTable
from condyle.solver import _sliding
from condyle.solver._patella_layout import H_FQ, H_NK, H_POSE0, MAX_KNOTS
from condyle.solver.sliding import pack_sliding
from condyle.solver.solve import solve_batch

__all__ = [
    "ANKLE_MM",
    "HIP_MM",
    "SquatResult",
    "solve_squat",
    "squat_loads",
]

# Default segment ends (a 1.75 m adult: thigh 0.245 H, shank 0.246 H, Winter 2009,
# Table 4.1, as condyle.limb.squat): the hip centre on the femoral long axis, the ankle
# centre on the tibial one, from the knee frames' origins.
HIP_MM = (0.0, 429.0, 0.0)
ANKLE_MM = (0.0, -430.0, 0.0)
TOL_NM = 0.01  # N m: a frame is balanced when |R| is below this
MAX_ITER = 40
MIN_TONE_N = 10.0  # the least quadriceps force: it seats the patella
MIN_ARM_MM = 5.0  # the smallest slope dR/dF_q used in a step (mm)
FD_STEP_RAD = 2e-5
DF_N = 10.0  # N: the quadriceps force step of the partial slope
START_ARM_MM = 45.0  # the first guess's moment arm (about the Lenhart knee's at 10 deg)
GRID_DEG = 2.0  # the squat is balanced on a grid this fine (and the frames asked)
MAX_STUCK = 3  # iterations with a failed frame before the weight is climbed to
LADDER_HALVINGS = 2  # the lightest squat climbed from: the weight / 2**2
LADDER_RATIO = 1.3  # the weight's growth per rung of the climb


@dataclass(frozen=True)
class SquatResult:
    """A squat solved by :func:`solve_squat`.

    ``kinematics`` is the knee's path with the quadriceps force of
    ``quadriceps_force_n`` (one value per frame); ``external_moment_nm`` is the ground
    reaction's flexion moment about the knee, ``residual_nm`` the knee's unbalanced
    flexion moment ``R`` (NaN where the frame failed), ``balanced`` where ``|R| <
    tol_nm`` in a converged frame, ``iterations`` the Newton iterations taken.
    """

    kinematics: object
    quadriceps_force_n: FloatArray
    external_moment_nm: FloatArray
    residual_nm: FloatArray
    balanced: np.ndarray
    iterations: int
    body_weight_n: float
    legs: int

    def to_dataframe(self):
        """The kinematics table with ``quadriceps_force_n``, ``external_moment_nm``,
        ``flexion_residual_nm`` and ``squat_balanced`` columns."""
        df = self.kinematics.to_dataframe()
        df["quadriceps_force_n"] = self.quadriceps_force_n
        df["external_moment_nm"] = self.external_moment_nm
        df["flexion_residual_nm"] = self.residual_nm
        df["squat_balanced"] = self.balanced
        return df

    def __repr__(self) -> str:
        n = len(self.balanced)
        return (
            f"<SquatResult: {self.body_weight_n:g} N on {self.legs} leg(s), "
            f"{int(np.sum(self.balanced))} of {n} frames balanced, peak quadriceps "
            f"{np.nanmax(self.quadriceps_force_n):.0f} N>"
        )


def _check(model, flex, body_weight_n, legs, hip_mm, ankle_mm):
    if not isinstance(model, KneeModel):
        raise TypeError("solve_squat() needs a KneeModel")
    if model.contact != "ligament" or model.patella is None:
        raise ValueError(
            "solve_squat: the squat's quadriceps acts through the patella; the model "
            f"{model.name!r} needs contact='ligament' and a patella (condyle model "
            "lenhart2015 --patella)"
        )
    f = _flexion_array(flex)
    if len(f) < 1 or len(f) > MAX_KNOTS:
        raise ValueError(f"solve_squat: 1 to {MAX_KNOTS} flexion frames, got {len(f)}")
    if np.any(np.diff(f) <= 0):
        raise ValueError("solve_squat: flexion_deg must increase")
    if not (math.isfinite(body_weight_n) and body_weight_n > 0):
        raise ValueError(f"solve_squat: body_weight_n must be > 0 N, got {body_weight_n}")
    if legs not in (1, 2):
        raise ValueError(f"solve_squat: legs must be 1 or 2, got {legs}")
    hip, ankle = np.asarray(hip_mm, float), np.asarray(ankle_mm, float)
    if hip.shape != (3,) or ankle.shape != (3,) or not np.isfinite([*hip, *ankle]).all():
        raise ValueError("solve_squat: hip_mm and ankle_mm must be 3 finite numbers")
    if hip[1] <= 50.0 or ankle[1] >= -50.0:
        raise ValueError(
            "solve_squat: the hip must lie above the knee (hip_mm y > 50 mm, femoral "
            "frame) and the ankle below it (ankle_mm y < -50 mm, tibial frame): "
            f"got {hip[1]:g} and {ankle[1]:g} mm (a unit slip?)"
        )
    return f, hip, ankle


def _flexion_array(flex):
    a = np.atleast_1d(np.asarray(flex, float))
    if a.ndim != 1 or not np.isfinite(a).all():
        raise ValueError("solve_squat: flexion_deg must be a 1-D sequence of numbers")
    return a


def squat_loads(flexion_deg, weight_n: float, hip_mm=HIP_MM, ankle_mm=ANKLE_MM):
    """The ground reaction on one leg at each frame: ``weight_n`` at the ankle,
    pointing at the hip (each in its own frame), in the tibial frame of the flexed
    reference pose (:mod:`condyle.model.loads`). Flexion turns about the z axis, so a
    left knee's table, in its own frame, is the same function of its own points."""
    hip, ankle = np.asarray(hip_mm, float), np.asarray(ankle_mm, float)
    rows = []
    for f in np.atleast_1d(np.asarray(flexion_deg, float)):
        r = jcs_rotation(math.radians(float(f)), 0.0, 0.0, "right")
        d = r.T @ hip - ankle
        rows.append(
            JointLoad(
                force_n=tuple(weight_n * d / np.linalg.norm(d)),
                point_mm=tuple(ankle),
            )
        )
    return LoadTable.from_loads(rows, source="squat ground reaction")


def _external_moment_nm(loads: LoadTable) -> FloatArray:
    """The ground reaction's flexion moment about the knee (N m, + flexing): flexion
    turns the tibia about -z of the femoral frame, so the moment is -(A x F)_z."""
    a, f = np.asarray(loads.point_mm), np.asarray(loads.force_n)
    return -(a[:, 0] * f[:, 1] - a[:, 1] * f[:, 0]) / 1000.0


class _Balance:
    """The knee's unbalanced flexion moment at solved frames (module docstring)."""

    def __init__(self, model: KneeModel):
        self.K = kernels(_sliding)
        self.zs = side_sign(model.side)
        p = pack_sliding(model)
        p[_sliding.S_LOAD : _sliding.S_LOAD + 8] = 0.0  # the load's part is exact
        self.o = int(p[_sliding.S_PAT])
        p[self.o + H_NK] = 0.0  # a constant quadriceps force, set per call
        self.h_fq = self.o + H_FQ
        self.params = p
        self.nl = int(p[_sliding.S_NLIG])
        uw = np.zeros((_sliding.UW_ROWS, 2))
        plat, size = _sliding.S_PLAT, _sliding.PLAT_SIZE
        uw[0] = p[plat : plat + 2]
        uw[1] = p[plat + size : plat + size + 2]
        pose0 = p[self.o + H_POSE0 :][:6]
        for i in range(6):
            uw[_sliding.UW_PATELLA + i // 2, i % 2] = pose0[i]
        self.uw0 = uw

    def _energy(self, alpha, q, uw):
        return self.K.evaluate(
            self.params,
            alpha,
            q,
            uw,
            np.zeros(5),
            np.zeros((5, 5)),
            1,
            self.K.make_ws(self.nl),
        )

    def moments_nmm(self, alpha, q, force, point, fqs, uw):
        """``R`` (N mm) at each quadriceps force of ``fqs``; ``uw`` warm-starts the
        contacts and the patella (updated to this frame's)."""
        zs = self.zs
        fl = np.array([force[0], force[1], zs * force[2]])
        pa = np.array([point[0], point[1], zs * point[2]])
        fs = jcs_rotation(alpha, 0.0, 0.0, "right") @ fl  # held in the femoral frame
        h = FD_STEP_RAD

        def work(a):
            return fs @ (jcs_rotation(a, q[0], q[1], "right") @ pa + q[2:5])

        m_load = (work(alpha + h) - work(alpha - h)) / (2 * h)
        out = []
        for j, fq in enumerate(fqs):
            self.params[self.h_fq] = fq
            for _ in range(2 if j == 0 else 1):  # seat the patella at this pose
                self._energy(alpha, q, uw)
            e = [self._energy(a, q, uw.copy()) for a in (alpha + h, alpha - h)]
            out.append((e[0] - e[1]) / (2 * h) - m_load)
        return out


def _residuals(bal, kin, loads, fq):
    """``R`` (N mm) and its partial slope in ``F_q`` at every converged frame."""
    n = len(fq)
    r, slope = np.full(n, np.nan), np.full(n, np.nan)
    uw = bal.uw0.copy()
    for i in range(n):
        if not kin.converged[i]:
            uw = bal.uw0.copy()
            continue
        t = kin.translation_mm[i]
        q = np.array(
            [
                math.radians(kin.adduction_deg[i]),
                math.radians(kin.internal_rotation_deg[i]),
                t[0],
                t[1],
                bal.zs * t[2],
            ]
        )
        a = math.radians(kin.flexion_deg[i])
        r0, r1 = bal.moments_nmm(
            a, q, loads.force_n[i], loads.point_mm[i], (fq[i], fq[i] + DF_N), uw
        )
        r[i], slope[i] = r0, (r1 - r0) / DF_N
    return r, slope


def _newton_step(fq, r, slope, ok, done, prev):
    """The next quadriceps forces (module docstring): the secant slope where the last
    step moved ``F_q`` by more than a newton, else the partial one."""
    if prev is not None:
        r_prev, f_prev = prev
        moved = np.abs(fq - f_prev) > 1.0
        sec = (r - r_prev) / np.where(moved, fq - f_prev, 1.0)
        slope = np.where(moved & np.isfinite(sec) & (sec > 0), sec, slope)
    step = -r / np.maximum(np.nan_to_num(slope, nan=MIN_ARM_MM), MIN_ARM_MM)
    return np.where(ok & ~done, np.maximum(fq + np.nan_to_num(step), MIN_TONE_N), fq)


class _Run:
    """The Newton iterations on ``F_q`` at one weight (module docstring)."""

    def __init__(self, model, flex, hip, ankle, bal, tol_nm, max_iter):
        self.model, self.flex, self.hip, self.ankle = model, flex, hip, ankle
        self.bal, self.tol_nmm, self.max_iter = bal, 1000.0 * tol_nm, max_iter
        self.iterations = 0

    def balance(self, w_leg, fq):
        """(the batch solve, F_q, R in N mm) after the iterations at ``w_leg``."""
        flex = self.flex
        loads = squat_loads(flex, w_leg, self.hip, self.ankle)
        f_good = np.full(len(flex), np.nan)  # each frame's last force that converged
        prev, stuck = None, 0
        for n in range(1, self.max_iter + 1):
            self.iterations += 1
            pat = replace(
                self.model.patella, quadriceps_table=tuple(zip(flex, fq, strict=True))
            )
            batch = solve_batch([self.model.replace(patella=pat)], flex, loads=loads)
            r, slope = _residuals(self.bal, batch[0], loads, fq)
            ok = np.isfinite(r)
            stuck = stuck + 1 if not ok.all() else 0
            f_good = np.where(ok, fq, f_good)
            slack = (fq <= MIN_TONE_N) & (r > 0.0)
            done = ok & ((np.abs(r) < self.tol_nmm) | slack)
            # frames past a failure are given up on once the others are balanced
            if (
                done.all()
                or n == self.max_iter
                or (stuck >= MAX_STUCK and done[ok].all())
            ):
                break
            # a failed frame backs off halfway to its last converged force: the step
            # that failed went too far (one that never converged keeps its force)
            back = np.where(np.isfinite(f_good), 0.5 * (fq + f_good), fq)
            step = _newton_step(fq, r, slope, ok, done, prev)
            fq, prev = np.where(ok, step, back), (r, fq)
        return batch, fq, r


def _unbalanced_message(asked, kin, fq, res_nm, balanced, tol_nm) -> str:
    def deg(mask):
        return ", ".join(f"{x:g}" for x in asked[mask][:8]) + " deg"

    failed = ~np.asarray(kin.converged) | ~np.isfinite(res_nm)
    slack = ~failed & ~balanced & (fq <= MIN_TONE_N) & (res_nm > 0)
    short = ~failed & ~balanced & ~slack
    parts = []
    if failed.any():
        parts.append(f"{deg(failed)} failed (the kinematics' status says why)")
    if slack.any():
        parts.append(
            f"{deg(slack)} extend with the quadriceps at its {MIN_TONE_N:g} N tone "
            "(the load's line runs in front of the knee: they would need a flexor)"
        )
    if short.any():
        parts.append(f"{deg(short)} not balanced when the iterations ran out")
    return (
        f"solve_squat: {int((~balanced).sum())} of {len(asked)} frames not balanced "
        f"within {tol_nm:g} N m: " + "; ".join(parts)
    )


def solve_squat(
    model: KneeModel,
    flexion_deg,
    *,
    body_weight_n: float = 700.0,
    legs: int = 2,
    hip_mm=HIP_MM,
    ankle_mm=ANKLE_MM,
    tol_nm: float = TOL_NM,
    max_iter: int = MAX_ITER,
) -> SquatResult:
    """Solve a squat of ``model`` (a ligament knee with its patella) through
    ``flexion_deg``: the quadriceps force at every frame that balances the ground
    reaction of ``body_weight_n / legs`` (module docstring).

    Never raises on a frame that fails or cannot be balanced: its ``balanced`` flag is
    false and the kinematics' status says why; a warning names the frames.
    ``ValueError`` for invalid arguments.
    """
    asked, hip, ankle = _check(model, flexion_deg, body_weight_n, legs, hip_mm, ankle_mm)
    flex = np.union1d(asked, np.arange(asked[0], asked[-1], GRID_DEG))
    if len(flex) > MAX_KNOTS:
        flex = asked
    w_leg = body_weight_n / legs
    bal = _Balance(model)
    m_flex = _external_moment_nm(squat_loads(flex, w_leg, hip, ankle))
    guess = np.maximum(1000.0 * m_flex / START_ARM_MM, MIN_TONE_N)
    run = _Run(model, flex, hip, ankle, bal, tol_nm, max_iter)
    kin, fq, r = run.balance(w_leg, guess)
    if not np.isfinite(r).all():  # climb to the weight from a lighter squat
        w, k = w_leg, 0
        while k < LADDER_HALVINGS:
            k += 1
            w = w_leg / 2.0**k
            _, fq_w, r_w = run.balance(w, guess * w / w_leg)
            if np.isfinite(r_w).all():
                break
        while np.isfinite(r_w).all() and w < w_leg:
            w_next = min(w_leg, w * LADDER_RATIO)
            kin_n, fq_n, r_n = run.balance(w_next, fq_w * w_next / w)
            if w_next == w_leg:  # the weight asked for: its answer, held or not
                kin, fq, r = kin_n, fq_n, r_n
            if w_next == w_leg or not np.isfinite(r_n).all():
                break
            w, fq_w, r_w = w_next, fq_n, r_n
    at = np.searchsorted(flex, asked)
    kin, fq, r = kin.frames(at)[0], fq[at], r[at]
    m_ext = _external_moment_nm(squat_loads(asked, w_leg, hip, ankle))
    n_it = run.iterations
    res_nm = r / 1000.0
    balanced = np.isfinite(res_nm) & (np.abs(res_nm) < tol_nm) & np.asarray(kin.converged)
    if not balanced.all():
        warnings.warn(
            _unbalanced_message(asked, kin, fq, res_nm, balanced, tol_nm), stacklevel=2
        )
    return SquatResult(
        kinematics=kin,
        quadriceps_force_n=fq,
        external_moment_nm=m_ext,
        residual_nm=res_nm,
        balanced=balanced,
        iterations=n_it,
        body_weight_n=float(body_weight_n),
        legs=int(legs),
    )
