"""Batch fit speed of this checkout against an earlier commit, in the same run.

The speed target of the robust default (issue 13: "batch fits/s not lower than today's")
compares two versions of the code, so both are timed here on the same point sets, in
alternating fresh interpreters (rounds), with scikit-image's EllipseModel timed in the
same rounds as a yardstick that does not change between versions. The earlier commit is
checked out in a temporary git worktree; its kernels compile there on first use.

Scenarios: the headline sets of benchmarks/fitting.py (200 points, 90-180 deg, clean
and with 10% outliers) and the widened grid (benchmarks/_arcs.py), all with the
default loss of each version.

Run:  python benchmarks/fitting_ab.py [--ref f5268de] [--sets 4000] [--rounds 3]
Last line: ``ab_ratio_clean=<R> ab_ratio_outliers=<R> ab_ratio_grid=<R>``: this
checkout's fits/s over the reference's, the median over rounds of the ratio within a
round (a shared machine's speed drifts between rounds; the paired ratio is steadier than
either side's best). The table also gives each side's best round and the spread.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _ab import ROOT, paired, run_worker, worktree

HERE = Path(__file__).resolve().parent

WORKER = """
import pickle, sys, time
import numpy as np
from condyle.fitting import fit_ellipses
with open(sys.argv[1], "rb") as f:
    scen = pickle.load(f)
fit_ellipses(scen["clean"][:20])
out = {}
for name, sets in scen.items():
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        fit_ellipses(sets)
        best = min(best, time.perf_counter() - t)
    out[name] = len(sets) / best
print(repr(out))
"""


def _scenarios(n_sets: int, seed: int, grid_sets: int) -> dict[str, list[np.ndarray]]:
    sys.path.insert(0, str(HERE))
    from _arcs import make_grid
    from fitting import make_cases

    return {
        "clean": [c["points"] for c in make_cases(n_sets, False, seed)],
        "outliers": [c["points"] for c in make_cases(n_sets, True, seed + 1)],
        "grid": [c["points"] for c in make_grid(grid_sets, seed + 7)],
    }


def _skimage_rate(sets) -> float:
    sys.path.insert(0, str(HERE))
    from fitting import skimage_fit

    t = time.perf_counter()
    for p in sets:
        skimage_fit(p)
    return len(sets) / (time.perf_counter() - t)


def _run(src: Path, data: Path) -> dict[str, float]:
    return run_worker(src, WORKER, str(data))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="f5268de", help="the earlier commit (git ref)")
    ap.add_argument("--sets", type=int, default=4000)
    ap.add_argument("--grid-sets", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=20261213)
    args = ap.parse_args()
    scen = _scenarios(args.sets, args.seed, args.grid_sets)
    with tempfile.TemporaryDirectory() as tmp, worktree(args.ref, Path(tmp)) as wt:
        data = Path(tmp) / "sets.pkl"
        data.write_bytes(pickle.dumps(scen))
        print(f"compiling the kernels of {args.ref} (first use) ...", flush=True)
        _run(wt, data)
        _run(ROOT, data)
        rates = {"new": [], "ref": [], "skimage": []}
        for k in range(args.rounds):
            rates["ref"].append(_run(wt, data))
            rates["new"].append(_run(ROOT, data))
            rates["skimage"].append({n: _skimage_rate(s[:1000]) for n, s in scen.items()})
            print(
                f"round {k + 1}: "
                + ", ".join(
                    f"{n} new {rates['new'][-1][n]:,.0f} ref {rates['ref'][-1][n]:,.0f}"
                    for n in scen
                ),
                flush=True,
            )
    print(
        f"\n{'scenario':10s} {'sets':>6s} {'new fits/s':>11s} {'ref fits/s':>11s} "
        f"{'new/ref':>8s} {'range':>13s} {'new/skimage':>12s} {'ref/skimage':>12s}"
    )
    ratio = {}
    for n, sets in scen.items():
        new = max(r[n] for r in rates["new"])
        ref = max(r[n] for r in rates["ref"])
        sk = max(r[n] for r in rates["skimage"])
        ratio[n], lo, hi = paired(
            [r[n] for r in rates["new"]], [r[n] for r in rates["ref"]]
        )
        print(
            f"{n:10s} {len(sets):6d} {new:11,.0f} {ref:11,.0f} {ratio[n]:8.3f} "
            f"{lo:6.3f}-{hi:6.3f} {new / sk:12.2f} {ref / sk:12.2f}"
        )
    print(
        f"(fits/s: best of {args.rounds} rounds; new/ref: median of the rounds' "
        f"paired ratios, range over rounds; reference {args.ref})"
    )
    print(
        f"\nab_ratio_clean={ratio['clean']:.3f} ab_ratio_outliers="
        f"{ratio['outliers']:.3f} ab_ratio_grid={ratio['grid']:.3f}"
    )


if __name__ == "__main__":
    main()
