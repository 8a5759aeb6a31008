"""Imposed flexion to secondary motions: ``solve`` and ``solve_batch``.

See :mod:`condyle.solver._kernels` for the equations. Left knees are solved as their
mirror image (z -> -z), which leaves the anatomical angles unchanged; translations,
contact points and displacements are mirrored back, so every output is in the knee's
own frames (x anterior, y proximal, z right).

Frame statuses, output columns and the Grood & Suntay translations are defined once,
in :mod:`condyle.solver.outputs` (its docstring has the status table).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from condyle._numba import kernels
from condyle._typing import ArrayLike, FloatArray
from condyle.geometry.frames import jcs_from_rotation, jcs_rotation, side_sign
from condyle.model.loads import LoadTable, as_load_table
from condyle.model.model import KneeModel
from condyle.solver import _kernels as K
from condyle.solver._pack import pack_model
from condyle.solver.kinematics import Kinematics, _kinematics, _sliding_kinematics
from condyle.solver.outputs import (
    STATUS,
    is_converged,
)

__all__ = [
    "STATUS",
    "Kinematics",
    "KinematicsBatch",
    "condyle_centres_in_tibia",
    "pack_model",
    "solve",
    "solve_batch",
]


def _flexion_rad(flexion_deg: ArrayLike) -> FloatArray:
    f = np.atleast_1d(np.asarray(flexion_deg, dtype=float))
    if f.ndim != 1 or f.size == 0:
        raise ValueError("flexion_deg must be a non-empty 1-D sequence of angles")
    if not np.all(np.isfinite(f)):
        raise ValueError("flexion_deg contains NaN or inf")
    if np.any(np.abs(f) > 170.0):
        raise ValueError("flexion_deg must be within -170..170 degrees")
    return np.radians(f)


@dataclass(frozen=True, slots=True)
class _Options:
    max_step_deg: float = 2.0
    min_step_deg: float = 1.0 / 64.0
    jump_mm: float = 1.0
    jump_mm_per_deg: float = 1.5

    def kernel_steps(self) -> tuple[float, float, float, float]:
        """(max_step, min_step, jump_mm, jump_mm_per_rad) as the kernels take them."""
        return (
            math.radians(self.max_step_deg),
            math.radians(self.min_step_deg),
            float(self.jump_mm),
            float(self.jump_mm_per_deg) * 180.0 / math.pi,
        )


# the paper-mode kernels' output rows, in their order
PAPER_OUTPUTS = (
    "q",
    "lam",
    "mu",
    "delta",
    "x",
    "g",
    "active",
    "status",
    "iter",
    "res",
    "stable",
    "kmin",
)


def _run(
    params_all: FloatArray,
    alphas: FloatArray,
    loads: FloatArray,
    n_iso_max: int,
    opts: _Options,
):
    n_m, n_f = params_all.shape[0], alphas.shape[0]
    o = {
        "q": np.full((n_m, n_f, 5), np.nan),
        "lam": np.full((n_m, n_f, 4), np.nan),
        "mu": np.full((n_m, n_f, max(n_iso_max, 1)), np.nan),
        "delta": np.full((n_m, n_f, 4, 3), np.nan),
        "x": np.full((n_m, n_f, 4, 3), np.nan),
        "g": np.full((n_m, n_f, 4), np.nan),
        "active": np.zeros((n_m, n_f, 4), bool),
        "status": np.zeros((n_m, n_f), np.int64),
        "iter": np.zeros((n_m, n_f), np.int64),
        "res": np.full((n_m, n_f), np.nan),
        "stable": np.zeros((n_m, n_f), bool),
        "kmin": np.full((n_m, n_f), np.nan),
    }
    kernels(K).solve_batch(
        params_all,
        alphas,
        loads,
        opts.kernel_steps(),
        tuple(o[k] for k in PAPER_OUTPUTS),
    )
    return o


def solve(
    model: KneeModel,
    flexion_deg: ArrayLike,
    *,
    loads=None,
    max_step_deg: float = 2.0,
    min_step_deg: float = 1.0 / 64.0,
) -> Kinematics:
    """Solve the knee along imposed flexion angles.

    Parameters
    ----------
    model : KneeModel
    flexion_deg : sequence of float
        The flexion path (degrees), solved in the order given by continuation from the
        reference pose at zero flexion.
    loads : LoadTable, path or sequence of JointLoad, optional
        One load per frame (:mod:`condyle.model.loads`), in place of the model's own
        load. The load changes at the previous frame's flexion, then the flexion
        moves; a constant table gives the constant-load path.
    max_step_deg, min_step_deg : float
        Continuation step control (steps are halved on failure or on a jump).

    Returns
    -------
    Kinematics
        Never raises on a frame that fails: its status says why (see the module
        docstring); ``ValueError`` only for invalid arguments.

    Examples
    --------
    >>> from condyle.testing import symmetric_model
    >>> kin = solve(symmetric_model(), [0.0, 30.0, 60.0])
    >>> [round(abs(float(v)), 9) for v in kin.internal_rotation_deg]
    [0.0, 0.0, 0.0]
    """
    if not isinstance(model, KneeModel):
        raise TypeError("solve() needs a KneeModel")
    batch = solve_batch(
        [model],
        flexion_deg,
        loads=loads,
        max_step_deg=max_step_deg,
        min_step_deg=min_step_deg,
    )
    return batch[0]


# entries of a batch's raw arrays that are per model, not per frame
_PER_MODEL_RAW = ("contact", "ffc", "plateau_fit")


class KinematicsBatch(Sequence[Kinematics]):
    """Results of :func:`solve_batch`: raw arrays (model, frame, ...) and per-model
    :class:`Kinematics` by indexing."""

    def __init__(self, models, flexion_deg, raw, n_iso, loads=None):
        self.contact = raw.get("contact", "paper")
        self.models = list(models)
        self.flexion_deg = flexion_deg
        self.raw = raw
        self.n_iso = n_iso
        self.loads = loads

    def __len__(self) -> int:
        return len(self.models)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        i = int(i)
        if i < 0:
            i += len(self)
        if self.contact == "ligament":
            k = _sliding_kinematics(self.models[i], self.flexion_deg, self.raw, i)
        else:
            k = _kinematics(
                self.models[i].side, self.flexion_deg, self.raw, i, self.n_iso[i]
            )
        return k if self.loads is None else replace(k, loads=self.loads[i])

    def frames(self, at) -> KinematicsBatch:
        """The batch restricted to the frames ``at`` (indices; the loads dropped)."""
        at = np.asarray(at, int)
        raw = {
            k: (v if k in _PER_MODEL_RAW else np.ascontiguousarray(v[:, at]))
            for k, v in self.raw.items()
        }
        return KinematicsBatch(self.models, self.flexion_deg[at], raw, self.n_iso)

    @property
    def status(self) -> np.ndarray:
        """(n_models, n_frames) status codes."""
        return self.raw["status"]

    def __repr__(self) -> str:
        st = np.asarray(self.raw["status"])
        ok = int(np.sum(is_converged(st)))
        return (
            f"<KinematicsBatch: {len(self)} models x {st.shape[1]} frames, "
            f"{self.contact} contact, {ok} of {st.size} frames converged>"
        )

    def _repr_html_(self) -> str:
        from condyle._display import table

        rows = []
        for i, m in enumerate(self.models):
            k = self[i]
            ir = np.asarray(k.internal_rotation_deg, float)
            fin = ir[np.isfinite(ir)]
            rows.append(
                (
                    getattr(m, "name", "") or str(i),
                    f"{int(np.sum(k.converged))} of {len(ir)}",
                    float(fin.min()) if fin.size else np.nan,
                    float(fin.max()) if fin.size else np.nan,
                )
            )
        return table(
            rows,
            caption=repr(self)[1:-1],
            header=("model", "converged", "internal rotation min", "max (deg)"),
        )


def solve_batch(
    models: Sequence[KneeModel],
    flexion_deg: ArrayLike,
    *,
    loads=None,
    max_step_deg: float = 2.0,
    min_step_deg: float = 1.0 / 64.0,
) -> KinematicsBatch:
    """Solve many models on the same flexion grid with the compiled batch kernel.

    Same answers as :func:`solve` one model at a time (the same kernel runs each
    model's path). ``loads``: one load table for every model (see :func:`solve`), or
    a list of :class:`LoadTable`, one per model.
    """
    models = list(models)
    if not models:
        raise ValueError("solve_batch needs at least one model")
    alphas = _flexion_rad(flexion_deg)
    if not (0 < min_step_deg <= max_step_deg):
        raise ValueError("need 0 < min_step_deg <= max_step_deg")
    modes = {m.contact for m in models}
    if len(modes) > 1:
        raise ValueError(
            "solve_batch: the models mix contact modes "
            f"{sorted(modes)}; solve each mode in its own batch"
        )
    opts = _Options(max_step_deg, min_step_deg)
    # report the flexion angles exactly as given (not via radians and back)
    flex_deg = np.atleast_1d(np.asarray(flexion_deg, dtype=float)).copy()
    tables = _tables(loads, len(models), len(alphas))
    packed_loads = _packed_loads(models, tables, len(alphas))
    if modes == {"ligament"}:
        from condyle.solver.sliding import pack_sliding, run_sliding

        packed = [pack_sliding(m) for m in models]
        width = max(len(p) for p in packed)
        params = np.zeros((len(models), width))
        for i, p in enumerate(packed):
            params[i, : len(p)] = p
        n_lig = max(len(m.ligaments) for m in models)
        raw = run_sliding(params, alphas, packed_loads, n_lig, opts)
        return KinematicsBatch(models, flex_deg, raw, [0] * len(models), tables)
    packed = [pack_model(m) for m in models]
    width = max(len(p) for p in packed)
    params = np.zeros((len(models), width))
    for i, p in enumerate(packed):
        params[i, : len(p)] = p
    n_iso = [sum(1 for lg in m.ligaments if lg.isometric) for m in models]
    raw = _run(params, alphas, packed_loads, max(n_iso), opts)
    return KinematicsBatch(models, flex_deg, raw, n_iso, tables)


def _tables(loads, n_models: int, n_frames: int) -> list[LoadTable] | None:
    """``loads`` of :func:`solve_batch` as one table per model (None: none)."""
    if loads is None:
        return None
    if isinstance(loads, (list, tuple)) and loads and isinstance(loads[0], LoadTable):
        if len(loads) != n_models:
            raise ValueError(
                f"solve_batch: {len(loads)} load tables for {n_models} models: give "
                "one table for all, or one per model"
            )
        return [as_load_table(t, n_frames) for t in loads]
    return [as_load_table(loads, n_frames)] * n_models


def _packed_loads(models, tables: list | None, n_frames: int) -> FloatArray:
    """(n_models, n_frames, 8) packed per-frame loads, mirrored per model's side, or
    (n_models, 0, 8) when the models keep their own loads."""
    if tables is None:
        return np.zeros((len(models), 0, 8))
    out = np.empty((len(models), n_frames, 8))
    for i, (m, t) in enumerate(zip(models, tables, strict=True)):
        out[i] = t.packed(side_sign(m.side))
    return out


def pose_from_kinematics(kin: Kinematics, frame: int):
    """(R, t) of the tibial frame in the femoral frame at one frame."""
    r = jcs_rotation(
        math.radians(kin.flexion_deg[frame]),
        math.radians(kin.adduction_deg[frame]),
        math.radians(kin.internal_rotation_deg[frame]),
        kin.side,
    )
    return r, kin.translation_mm[frame]


_ = jcs_from_rotation  # re-exported for users of this module


def condyle_centres_in_tibia(model: KneeModel, kin: Kinematics) -> FloatArray:
    """(n, 2, 3): each condyle's centre (``xc, yc, z``; medial, lateral) in the tibial
    frame at every frame (NaN where the frame failed). Its x is the condyle's
    anteroposterior position on the tibia: its change with flexion is the femoral
    rollback of either contact mode (imaging studies track the same point, the
    flexion-facet centre: Iwaki et al. 2000, Johal et al. 2005)."""
    n = len(kin.flexion_deg)
    out = np.full((n, 2, 3), np.nan)
    for i in range(n):
        if not kin.converged[i]:
            continue
        r, t = pose_from_kinematics(kin, i)
        for k, c in enumerate((model.medial, model.lateral)):
            out[i, k] = r.T @ (np.array([c.xc_mm, c.yc_mm, c.z_mm]) - t)
    return out
