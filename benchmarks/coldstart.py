"""Cold start: every command's first call on a fresh installation, as whole processes.

Cold: each command runs in a fresh interpreter with ``NUMBA_CACHE_DIR`` pointed at an
empty folder of its own (a fresh installation, as far as compiled kernels go). Warm:
one cache filled by ``condyle warmup`` (timed), then the same commands again. Commands:
``condyle --help``, ``condyle fit`` on 200 points, ``condyle solve`` of the shipped knee
over 0:120:1, ``condyle study run studies/examples/oat_small.toml`` and ``condyle run
studies/paper.toml`` into an empty output folder. After each command, the processes it
left running are counted (they carry a tag in their environment) and stopped.

``--ref COMMIT`` times that commit too, in the same run (a temporary git worktree on
``PYTHONPATH``, the same interpreter and packages), so that before and after are
measured on the same machine under the same load. ``--cores 1`` runs every command
under ``taskset -c 0`` (a laptop-class stand-in). A command that fails is reported as
failed with its last error line, and the run goes on.

Targets, as ratios to times of the same run (machines differ by several times): a cold
``fit``, ``solve`` and small ``study run`` (interpreted) within 3x their compiled time;
the cold main job faster than compiling first and then running (``warmup`` plus the
warm main job), since the compile overlaps the fits; ``--help`` <= 0.5 s; and no
process left behind.

Last line: ``cold_fit_s=... cold_solve_s=... cold_run_s=... warm_run_s=... left_behind=...``
(this checkout).
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _points(path: Path) -> None:
    rng = np.random.default_rng(7)
    t = np.linspace(0.2, 2.6, 200)
    xy = np.column_stack([26 * np.cos(t), 21 * np.sin(t)]) + rng.normal(0, 0.1, (200, 2))
    np.savetxt(path, xy, delimiter=",", header="x_mm,y_mm", comments="")


def _tagged(tag: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes().split(b"\0")
            state = (d / "stat").read_text().rpartition(")")[2].split()[0]
        except (OSError, IndexError):
            continue
        if f"CONDYLE_BENCH_TAG={tag}".encode() in env and state != "Z":
            found.append(int(d.name))
    return found


class Version:
    """One version of condyle: this checkout, or a commit in a worktree."""

    def __init__(self, label: str, root: Path, cores: int) -> None:
        self.label, self.root, self.cores = label, root, cores

    def run(self, args: list[str], cache: Path) -> tuple[float, str, int]:
        """Seconds, a note (the kernels line, or the error), processes left behind."""
        tag = uuid.uuid4().hex
        env = {k: v for k, v in os.environ.items() if not k.startswith("CONDYLE_")}
        env.update(
            NUMBA_CACHE_DIR=str(cache),
            CONDYLE_BENCH_TAG=tag,
            PYTHONPATH=str(self.root) + os.pathsep + env.get("PYTHONPATH", ""),
        )
        cmd = [sys.executable, "-m", "condyle.cli", *args]
        if self.cores == 1 and shutil.which("taskset"):
            cmd = ["taskset", "-c", "0", *cmd]
        t = time.perf_counter()
        p = subprocess.run(cmd, cwd=self.root, env=env, capture_output=True, text=True)
        dt = time.perf_counter() - t
        left = _tagged(tag)
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if p.returncode != 0:
            last = (p.stderr.strip().splitlines() or ["?"])[-1]
            return math.nan, f"FAILED ({p.returncode}): {last[:100]}", len(left)
        notice = [ln for ln in p.stderr.splitlines() if "kernels" in ln]
        return dt, (notice[0] if notice else ""), len(left)


def _commands(work: Path, skip_run: bool) -> dict[str, list[str]]:
    pts = work / "points.csv"
    _points(pts)
    cmds = {
        "help": ["--help"],
        "fit": ["fit", str(pts)],
        "solve": [
            "solve",
            "studies/models/knee_a.toml",
            "--flexion",
            "0:120:1",
            "--out",
            str(work / "kin_{tag}.csv"),
        ],
        "study": [
            "study",
            "run",
            "studies/examples/oat_small.toml",
            "--out",
            str(work / "study_{tag}"),
            "--no-plot",
            "--quiet",
        ],
        "run": ["run", "studies/paper.toml", "--out", str(work / "paper_{tag}")],
    }
    if skip_run:
        cmds.pop("run")
    return cmds


def _measure(v: Version, cmds: dict[str, list[str]], work: Path) -> dict:
    res: dict = {"cold": {}, "warm": {}, "left": 0}
    for name, cmd in cmds.items():
        cache = work / f"cache_{v.label}_cold_{name}"
        cache.mkdir()
        c = [a.replace("{tag}", f"{v.label}_cold") for a in cmd]
        dt, note, left = v.run(c, cache)
        res["cold"][name] = dt
        res["left"] += left
        print(f"{v.label:6s} cold  {name:6s} {dt:7.2f} s  left {left}  {note[:100]}")
    warm = work / f"cache_{v.label}_warm"
    warm.mkdir()
    dt, note, left = v.run(["warmup"], warm)
    res["left"] += left
    res["warmup"] = dt
    print(f"{v.label:6s} condyle warmup (all kernels): {dt:.1f} s  {note[:80]}")
    for name, cmd in cmds.items():
        c = [a.replace("{tag}", f"{v.label}_warm") for a in cmd]
        dt, note, left = v.run(c, warm)
        res["warm"][name] = dt
        res["left"] += left
        print(f"{v.label:6s} warm  {name:6s} {dt:7.2f} s  left {left}  {note[:100]}")
    return res


def _worktree(ref: str, work: Path) -> Path:
    dest = work / "ref"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(dest), ref],
        check=True,
        capture_output=True,
    )
    return dest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-run", action="store_true", help="leave out the main job")
    ap.add_argument("--ref", help="also time this commit, in the same run")
    ap.add_argument("--cores", type=int, default=0, help="1: run under taskset -c 0")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="condyle-coldstart-"))
    cmds = _commands(work, args.skip_run)
    print(
        f"python {sys.version.split()[0]}, {os.cpu_count()} cores"
        f"{' (commands on one: taskset -c 0)' if args.cores == 1 else ''}; work {work}"
    )
    versions = [Version("this", ROOT, args.cores)]
    try:
        if args.ref:
            versions.insert(0, Version("ref", _worktree(args.ref, work), args.cores))
        results = {v.label: _measure(v, cmds, work) for v in versions}
    finally:
        if args.ref:
            subprocess.run(
                [
                    "git",
                    "-C",
                    str(ROOT),
                    "worktree",
                    "remove",
                    "--force",
                    str(work / "ref"),
                ],
                capture_output=True,
            )
        shutil.rmtree(work, ignore_errors=True)
    if args.ref:
        print(f"\n{'':14s} {'ref ' + args.ref[:10]:>16s} {'this':>10s}  this/ref")
        for phase in ("cold", "warm"):
            for name in cmds:
                a, b = results["ref"][phase][name], results["this"][phase][name]
                print(f"{phase:5s} {name:8s} {a:16.2f} {b:10.2f}  {b / a:8.2f}")
        print(
            f"processes left behind: ref {results['ref']['left']}, this "
            f"{results['this']['left']}"
        )
    this = results["this"]
    for k in ("fit", "solve", "study"):
        if k in this["cold"]:
            r = this["cold"][k] / this["warm"][k]
            ok = "meets" if r <= 3.0 else "MISSES"
            print(f"target cold {k} <= 3x compiled: {r:.2f}x ({ok})")
    if "run" in this["cold"]:
        lim = this["warmup"] + this["warm"]["run"]
        ok = "meets" if this["cold"]["run"] <= lim else "MISSES"
        print(
            f"target cold run <= warmup + warm run = {lim:.1f} s: "
            f"{this['cold']['run']:.2f} s ({ok})"
        )
    ok = "meets" if this["cold"]["help"] <= 0.5 else "MISSES"
    print(f"target cold help <= 0.5 s: {this['cold']['help']:.2f} s ({ok})")
    print(
        f"target no process left behind: {this['left']} ({'meets' if this['left'] == 0 else 'MISSES'})"
    )
    print(
        f"cold_fit_s={this['cold']['fit']:.2f} cold_solve_s={this['cold']['solve']:.2f} "
        f"cold_run_s={this['cold'].get('run', math.nan):.2f} "
        f"warm_run_s={this['warm'].get('run', math.nan):.2f} left_behind={this['left']}"
    )


if __name__ == "__main__":
    main()
