"""Paper-mode solver speed and answers of this checkout against an earlier commit, in
the same run.

Issue 27 asks that a change to the kernels keep every answer (the solver to 1e-12) and
the speed, each measured against the pre-change commit in the same run. Both versions
solve the models of ``benchmarks/solver.py`` (the shipped knee A and seeded variations
of its ten condyle-ellipse parameters, 0-90 deg in 1-deg steps, 700 N) in alternating
fresh interpreters (rounds), each version with its own kernel cache; the earlier commit
is checked out in a temporary git worktree, and its kernels compile there on first use.
A round's rate is the best of three batch solves. The answers are compared frame by
frame: the largest difference of the pose (deg, mm), contact forces (N) and statuses.

Run:  python benchmarks/solver_ab.py --ref 05926fb [--models 3000] [--rounds 8]
Last line: ``ab_ratio=<R> max_pose_diff=<D> status_diffs=<N>``: this checkout's
frames/s over the reference's (the median over rounds of the paired ratio), the
largest pose difference and the number of frames whose status differs.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _ab import ROOT, paired, run_worker, worktree

# The worker runs in either checkout (its cwd), so it uses only what every compared
# commit's benchmarks/solver.py has (make_models); its timing loop stays here.
WORKER = """
import sys, time
import numpy as np
sys.path.insert(0, "benchmarks")
from condyle.anatomy import extract_knee
from condyle.model import model_from_geometry
from condyle.solver import solve_batch
from solver import make_models
g = extract_knee("meshes/mskt_kneeA_R_femur_bone.ply", "meshes/mskt_kneeA_R_tibia_bone.ply")
models = make_models(model_from_geometry(g), int(sys.argv[1]), 4)
flex = np.arange(0.0, 91.0, 1.0)
solve_batch(models[:2], flex)  # compile / load the cached kernels
best = np.inf
for _ in range(3):
    t = time.perf_counter()
    b = solve_batch(models, flex)
    best = min(best, time.perf_counter() - t)
if len(sys.argv) > 2:
    np.savez(sys.argv[2], q=b.raw["q"], lam=b.raw["lam"], status=b.status)
print(repr({"rate": len(models) * len(flex) / best, "iter": float(b.raw["iter"].mean())}))
"""


def _answers(new: Path, ref: Path) -> tuple[float, float, int, int]:
    """(largest pose difference, largest contact-force difference, frames whose
    status differs, frames compared) of two saved batches."""
    a, b = np.load(new), np.load(ref)
    q = np.abs(a["q"] - b["q"])
    q[..., :2] = np.degrees(q[..., :2])  # rotations in degrees
    both = np.isfinite(a["q"]).all(-1) & np.isfinite(b["q"]).all(-1)
    pose = float(q[both].max()) if both.any() else 0.0
    lam = np.abs(a["lam"] - b["lam"])[both]
    force = float(np.nanmax(lam)) if lam.size else 0.0
    return pose, force, int((a["status"] != b["status"]).sum()), int(a["status"].size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", required=True, help="the earlier commit (git ref)")
    ap.add_argument("--models", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp, worktree(args.ref, Path(tmp)) as wt:
        tmp = Path(tmp)
        side = {"new": (ROOT, tmp / "cache_new"), "ref": (wt, tmp / "cache_ref")}
        print("compiling the kernels of both versions (first use) ...", flush=True)
        for name, (src, cache) in side.items():
            run_worker(
                src, WORKER, str(args.models), str(tmp / f"{name}.npz"), cache=cache
            )
        pose, force, n_status, n_frames = _answers(tmp / "new.npz", tmp / "ref.npz")
        rates = {"new": [], "ref": []}
        for k in range(args.rounds):
            for name, (src, cache) in (("ref", side["ref"]), ("new", side["new"])):
                out = run_worker(src, WORKER, str(args.models), cache=cache)
                rates[name].append(out["rate"])
            print(
                f"round {k + 1}: new {rates['new'][-1]:,.0f} ref {rates['ref'][-1]:,.0f} "
                f"frames/s (Newton iterations per frame {out['iter']:.3f})",
                flush=True,
            )
    med, lo, hi = paired(rates["new"], rates["ref"])
    print(
        f"\nframes/s, best of {args.rounds} rounds: new {max(rates['new']):,.0f}, "
        f"ref {max(rates['ref']):,.0f}; medians {np.median(rates['new']):,.0f} and "
        f"{np.median(rates['ref']):,.0f}; new/ref {med:.3f} (rounds {lo:.3f}-{hi:.3f}; "
        f"reference {args.ref})"
    )
    print(
        f"answers on {n_frames} frames: pose within {pose:.2e} (deg, mm), contact "
        f"forces within {force:.2e} N, {n_status} statuses differ"
    )
    print(f"\nab_ratio={med:.3f} max_pose_diff={pose:.2e} status_diffs={n_status}")


if __name__ == "__main__":
    main()
