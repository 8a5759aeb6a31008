"""Study benchmark: end-to-end wall time and peak memory of whole studies.

1. The paper's one-at-a-time study (``studies/paper_oat.toml``: 10 parameters x 11
   levels + baseline = 111 cases x 91 flexion steps), results written as Parquet.
2. A 10,000-case Latin-hypercube study of the same ten parameters (91 steps), on a
   local process pool of 2 workers.
3. Memory flat in the number of cases: the Latin-hypercube study at 1,000 and 10,000
   cases (and 100,000 with ``--big``), peak resident memory of the main process and of
   the largest worker.

Every study runs in a fresh interpreter (so peaks are per study); wall time is from the
call of ``run_study`` to its return (study files parsed, cases solved, every part file
written). Last line: ``paper_oat_s=<T> lhs10k_s=<T> peak_rss_mb=<M>``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

RUNNER = textwrap.dedent("""
    import json, resource, sys, time
    from condyle.study import load_study, run_study
    spec = load_study(sys.argv[1])
    t = time.perf_counter()
    res = run_study(spec, output=sys.argv[2], workers=int(sys.argv[3]) or None)
    dt = time.perf_counter() - t
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps({"seconds": dt, "cases": res.n_cases, "self_mb": self_mb,
                      "child_mb": child_mb}))
""")

LHS = """
name = "lhs{n}"
seed = 11
[model]
file = "{model}"
[flexion]
range_deg = [0, 90, 1]
[design]
kind = "lhs"
n = {n}
[parameters]
"lateral.a_mm" = {{ delta = 1.0 }}
"lateral.b_mm" = {{ delta = 1.0 }}
"lateral.xc_mm" = {{ delta = 1.0 }}
"lateral.yc_mm" = {{ delta = 1.0 }}
"lateral.theta_deg" = {{ delta = 4.0 }}
"medial.a_mm" = {{ delta = 1.0 }}
"medial.b_mm" = {{ delta = 1.0 }}
"medial.xc_mm" = {{ delta = 1.0 }}
"medial.yc_mm" = {{ delta = 1.0 }}
"medial.theta_deg" = {{ delta = 4.0 }}
"""


def run(study: Path, out: Path, workers: int) -> dict:
    r = subprocess.run(
        [sys.executable, "-c", RUNNER, str(study), str(out), str(workers)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also 100,000 cases")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    model = Path("studies/models/knee_a.toml").resolve()
    # warm the kernel cache so that no run pays the compilation
    run(Path("studies/examples/oat_small.toml").resolve(), tmp / "warm", 1)
    r = run(Path("studies/paper_oat.toml").resolve(), tmp / "paper_oat", 0)
    print(
        f"paper OAT study: {r['cases']} cases x 91 frames in {r['seconds']:.2f} s "
        f"(target 2 s), peak RSS {r['self_mb']:.0f} MB"
    )
    paper_s = r["seconds"]
    sizes = [1000, 10000] + ([100000] if args.big else [])
    peaks = {}
    t10k = None
    for n in sizes:
        study = tmp / f"lhs{n}.toml"
        study.write_text(LHS.format(n=n, model=model))
        r = run(study, tmp / f"lhs{n}", 2)
        peaks[n] = max(r["self_mb"], r["child_mb"])
        print(
            f"LHS {n:>6} cases x 91 frames on 2 workers: {r['seconds']:.1f} s "
            f"({n * 91 / r['seconds']:,.0f} frames/s), peak RSS main {r['self_mb']:.0f} "
            f"MB, largest worker {r['child_mb']:.0f} MB"
        )
        if n == 10000:
            t10k = r["seconds"]
    print(
        "peak memory vs cases: " + ", ".join(f"{n}: {m:.0f} MB" for n, m in peaks.items())
    )
    print(
        f"paper_oat_s={paper_s:.2f} lhs10k_s={t10k:.1f} peak_rss_mb={max(peaks.values()):.0f}"
    )


if __name__ == "__main__":
    main()
