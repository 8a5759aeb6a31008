"""Solver benchmark: the compiled batch solver against a naive per-frame scipy solve.

Models: the shipped MRI knee (meshes/mskt_kneeA_R_*, geometry extracted by
``condyle.anatomy``) and random variations of its ten condyle-ellipse parameters
(semi-axes and centres +-1 mm, rotations +-2 deg; seeded). Flexion 0..90 deg in 1-deg
steps (91 frames per model). Elastic menisci (1000 N/mm), 700 N compression, 200 N/mm
mediolateral restraint: the defaults.

Naive baseline: every frame solved on its own by ``scipy.optimize.root`` (hybr, finite-
difference Jacobian) on the independent Newton-Euler residual of
``condyle.solver.reference`` (21 unknowns), started from the previous frame's answer,
on the first few models. Agreement is checked on the same frames. One core.

Last line: ``frames_per_s=<N> speedup_vs_naive=<R>``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from condyle.anatomy import extract_knee
from condyle.model import model_from_geometry
from condyle.solver import solve_batch
from condyle.solver.reference import reference_solve_frame

PARAMS = [
    f"{s}.{p}" for s in ("lateral", "medial") for p in ("a_mm", "b_mm", "xc_mm", "yc_mm")
]
ANGLES = ["lateral.theta_deg", "medial.theta_deg"]


def make_models(base, n, seed):
    rng = np.random.default_rng(seed)
    flat = base.to_flat_dict()
    models = [base]
    for _ in range(n - 1):
        kw = {p: flat[p] + rng.uniform(-1.0, 1.0) for p in PARAMS}
        kw.update({p: flat[p] + rng.uniform(-2.0, 2.0) for p in ANGLES})
        models.append(base.with_params(**kw))
    return models


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=int, default=10000)
    ap.add_argument("--naive-models", type=int, default=3)
    ap.add_argument("--seed", type=int, default=4)
    args = ap.parse_args()
    g = extract_knee(
        "meshes/mskt_kneeA_R_femur_bone.ply", "meshes/mskt_kneeA_R_tibia_bone.ply"
    )
    base = model_from_geometry(g)
    flex = np.arange(0.0, 91.0, 1.0)
    models = make_models(base, args.models, args.seed)
    solve_batch(models[:2], flex)  # compile / load the cached kernels
    t_batch = np.inf
    for _ in range(2):
        t = time.perf_counter()
        batch = solve_batch(models, flex)
        t_batch = min(t_batch, time.perf_counter() - t)
    n_frames = len(models) * len(flex)
    rate = n_frames / t_batch
    st = batch.status
    print(
        f"batch: {len(models)} models x {len(flex)} frames = {n_frames} frames in "
        f"{t_batch:.2f} s -> {rate:,.0f} frames/s "
        f"(mean {batch.raw['iter'].mean():.2f} Newton iterations per frame)"
    )
    names = {
        0: "ok",
        1: "unstable",
        -2: "fold",
        -5: "not reached",
        -6: "bad start",
        -1: "no convergence",
        -3: "active set",
        -4: "lost contact",
    }
    counts = {
        names.get(int(k), str(k)): int(v)
        for k, v in zip(*np.unique(st, return_counts=True), strict=True)
    }
    print(
        f"frame status: {counts}; models solved 0-90 deg entirely: "
        f"{int((st == 0).all(axis=1).sum())}/{len(models)}"
    )
    # naive baseline
    t = time.perf_counter()
    n_naive = 0
    worst_angle = 0.0
    worst_trans = 0.0
    for i in range(args.naive_models):
        kin = batch[i]
        x = np.r_[
            math.radians(kin.adduction_deg[0]),
            math.radians(kin.internal_rotation_deg[0]),
            kin.translation_mm[0],
            kin.contact_forces_n[0],
            kin.meniscus_displacement_mm[0].ravel(),
        ]
        x = x + np.r_[0.01, 0.01, 0.5, 0.5, 0.5, np.zeros(16)]
        for f, fl in enumerate(flex):
            res = reference_solve_frame(models[i], math.radians(fl), x)
            x = res.x
            n_naive += 1
            if kin.converged[f]:
                worst_angle = max(
                    worst_angle,
                    abs(math.degrees(x[0]) - kin.adduction_deg[f]),
                    abs(math.degrees(x[1]) - kin.internal_rotation_deg[f]),
                )
                worst_trans = max(
                    worst_trans, float(np.abs(x[2:5] - kin.translation_mm[f]).max())
                )
    t_naive = time.perf_counter() - t
    naive_rate = n_naive / t_naive
    print(
        f"naive per-frame scipy.optimize.root (hybr, FD Jacobian): {n_naive} frames in "
        f"{t_naive:.2f} s -> {naive_rate:,.0f} frames/s"
    )
    print(
        f"agreement on those frames: angles within {worst_angle:.2e} deg, translations "
        f"within {worst_trans:.2e} mm"
    )
    print(f"frames_per_s={rate:.0f} speedup_vs_naive={rate / naive_rate:.0f}")


if __name__ == "__main__":
    main()
