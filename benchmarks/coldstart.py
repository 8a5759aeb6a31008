"""Cold start: every command's first call on a fresh installation, as whole processes.

Cold: each command runs in a fresh interpreter with ``NUMBA_CACHE_DIR`` pointed at an
empty folder of its own (a fresh installation, as far as compiled kernels go); the
background compiles a command starts are stopped before the next one is timed, so they
do not slow it. Warm: one cache filled by ``condyle warmup`` (timed), then the same
commands again. Commands: ``condyle --help``, ``condyle fit`` on 200 points,
``condyle solve`` of the shipped knee over 0:120:1, ``condyle study run
studies/examples/oat_small.toml`` and ``condyle run studies/paper.toml`` into an empty
output folder. Targets on 2 cores: cold fit <= 5 s, cold solve <= 10 s, cold main job
<= 60 s, ``--help`` <= 0.5 s.

Last line: ``cold_fit_s=... cold_solve_s=... cold_run_s=... warm_run_s=...``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _points(path: Path) -> None:
    rng = np.random.default_rng(7)
    t = np.linspace(0.2, 2.6, 200)
    xy = np.column_stack([26 * np.cos(t), 21 * np.sin(t)]) + rng.normal(0, 0.1, (200, 2))
    np.savetxt(path, xy, delimiter=",", header="x_mm,y_mm", comments="")


def _kill_background() -> None:
    out = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout
    for line in out.splitlines()[1:]:
        pid, _, args = line.strip().partition(" ")
        if "condyle._warmup" in args and int(pid) != os.getpid():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def _time(cmd: list[str], cache: Path, cwd: Path) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env.pop("CONDYLE_KERNELS", None)
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    notice = [ln for ln in p.stderr.splitlines() if "kernels" in ln]
    return dt, notice[0] if notice else ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-run", action="store_true", help="leave out the main job")
    args = ap.parse_args()
    exe = shutil.which("condyle") or "condyle"
    work = Path(tempfile.mkdtemp(prefix="condyle-coldstart-"))
    pts = work / "points.csv"
    _points(pts)
    cmds = {
        "help": [exe, "--help"],
        "fit": [exe, "fit", str(pts)],
        "solve": [
            exe,
            "solve",
            "studies/models/knee_a.toml",
            "--flexion",
            "0:120:1",
            "--out",
            str(work / "kin.csv"),
        ],
        "study": [
            exe,
            "study",
            "run",
            "studies/examples/oat_small.toml",
            "--out",
            str(work / "study_{tag}"),
            "--no-plot",
            "--quiet",
        ],
        "run": [exe, "run", "studies/paper.toml", "--out", str(work / "paper_{tag}")],
    }
    if args.skip_run:
        cmds.pop("run")
    res: dict[str, dict[str, float]] = {"cold": {}, "warm": {}}
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores; work folder {work}")
    for name, cmd in cmds.items():
        cache = work / f"cache_cold_{name}"
        cache.mkdir()
        c = [a.replace("{tag}", "cold") for a in cmd]
        _kill_background()
        dt, notice = _time(c, cache, ROOT)
        res["cold"][name] = dt
        print(f"cold  {name:6s} {dt:7.2f} s  {notice[:110]}")
    _kill_background()
    warm = work / "cache_warm"
    warm.mkdir()
    dt, _ = _time([exe, "warmup"], warm, ROOT)
    print(f"condyle warmup (all kernels, 2 processes): {dt:.1f} s")
    for name, cmd in cmds.items():
        c = [a.replace("{tag}", "warm") for a in cmd]
        dt, notice = _time(c, warm, ROOT)
        res["warm"][name] = dt
        print(f"warm  {name:6s} {dt:7.2f} s  {notice[:110]}")
    targets = {"help": 0.5, "fit": 5.0, "solve": 10.0, "run": 60.0}
    for k, lim in targets.items():
        if k in res["cold"]:
            ok = "meets" if res["cold"][k] <= lim else "MISSES"
            print(f"target cold {k} <= {lim:g} s: {res['cold'][k]:.2f} s ({ok})")
    shutil.rmtree(work, ignore_errors=True)
    print(
        f"cold_fit_s={res['cold']['fit']:.2f} cold_solve_s={res['cold']['solve']:.2f} "
        f"cold_run_s={res['cold'].get('run', float('nan')):.2f} "
        f"warm_run_s={res['warm'].get('run', float('nan')):.2f}"
    )


if __name__ == "__main__":
    main()
