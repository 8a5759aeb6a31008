"""Mutation testing of condyle's modules, the compiled kernels included.

A mutant is one small change to one source file: an arithmetic or augmented-assignment
operator swapped (``+``/``-``, ``*``/``/``, ``**``/``*``, ``//``/``/``, ``%``/``//``), a
comparison moved across its boundary (``<``/``<=``, ``>``/``>=``, ``==``/``!=``,
``is``/``is not``, ``in``/``not in``), ``and``/``or`` swapped, a unary ``-`` or ``not``
dropped, a number changed (``n`` -> ``n + 1``) or a boolean flipped. Docstrings, other
strings, annotations, decorators and lines marked ``# pragma: no mutate`` are left
alone. The change is spliced into the file's text (everything else stays byte for
byte), and a mutant that does not change the syntax tree is not counted.

Each selection in ``selections.toml`` names source files and a fast test selection. The
runner copies the repository's files to a scratch folder per worker, checks that the
selection passes unmutated, and runs it once per mutant, with a time limit of three
times the clean run plus 60 s: a failing or timed-out run kills the mutant, a passing
one survives (an erroring run, pytest's exit code 2 or 3, as when the mutant breaks an import, kills too). Kernel selections run with ``NUMBA_DISABLE_JIT=1`` (every kernel is its
plain Python function, :func:`condyle._numba.jit`), so a mutant costs no compile.
A selection may sample its mutants (a fixed seed): the report gives the total.

    python -m tests.mutation.mutate list limb            # the mutants, numbered
    python -m tests.mutation.mutate run limb --jobs 2    # results/mutation/limb.jsonl
    python -m tests.mutation.mutate show limb 17         # one mutant as a diff
    python -m tests.mutation.mutate report               # per selection and file

Survivors are classified by hand in ``survivors.toml`` (equivalent, with the reason;
or killed by a named test added since).
"""

from __future__ import annotations

import argparse
import ast
import difflib
import fnmatch
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
OUT = ROOT / "results" / "mutation"

_BINOP = {
    ast.Add: (ast.Sub, "+", "-"),
    ast.Sub: (ast.Add, "-", "+"),
    ast.Mult: (ast.Div, "*", "/"),
    ast.Div: (ast.Mult, "/", "*"),
    ast.Pow: (ast.Mult, "**", "*"),
    ast.FloorDiv: (ast.Div, "//", "/"),
    ast.Mod: (ast.FloorDiv, "%", "//"),
}
_CMP = {
    ast.Lt: ("<", "<="),
    ast.LtE: ("<=", "<"),
    ast.Gt: (">", ">="),
    ast.GtE: (">=", ">"),
    ast.Eq: ("==", "!="),
    ast.NotEq: ("!=", "=="),
    ast.Is: ("is", "is not"),
    ast.IsNot: ("is not", "is"),
    ast.In: ("in", "not in"),
    ast.NotIn: ("not in", "in"),
}


@dataclass(frozen=True)
class Mutant:
    path: str  # relative to the repository
    line: int
    start: int  # character offsets into the file's text
    end: int
    new: str
    what: str

    def apply(self, text: str) -> str:
        return text[: self.start] + self.new + text[self.end :]

    @property
    def key(self) -> str:
        return f"{self.path}:{self.line}:{self.start}:{self.what}"


def _offsets(text: str) -> list[int]:
    """Character offset of each line's start (1-based lines)."""
    out = [0, 0]
    for line in text.splitlines(keepends=True):
        out.append(out[-1] + len(line))
    return out


def _pos(lines: list[str], starts: list[int], lineno: int, col_bytes: int) -> int:
    """Character offset of an AST (line, utf-8 byte column) position."""
    line = lines[lineno - 1]
    col = len(line.encode("utf-8")[:col_bytes].decode("utf-8", "replace"))
    return starts[lineno] + col


def _find_token(text: str, a: int, b: int, token: str) -> int:
    """Offset of ``token`` in text[a:b] outside comments, as a whole operator."""
    i = a
    while i < b:
        c = text[i]
        if c == "#":
            while i < b and text[i] != "\n":
                i += 1
            continue
        if text.startswith(token, i):
            before = text[i - 1] if i > 0 else " "
            after = text[i + len(token)] if i + len(token) < len(text) else " "
            word = token[0].isalpha()
            if word and (before.isalnum() or before == "_" or after.isalnum()):
                i += 1
                continue
            if not word and (after in "*/=<>!" or before in "*/=<>!"):
                i += 1
                continue
            return i
        i += 1
    return -1


def _skipped_nodes(tree: ast.AST) -> set[int]:
    """ids of nodes not to mutate: docstrings, annotations, decorators, __all__."""
    skip: set[int] = set()

    def mark(node):
        for sub in ast.walk(node):
            skip.add(id(sub))

    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            for d in node.decorator_list:
                mark(d)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.returns is not None:
                    mark(node.returns)
                for a in node.args.args + node.args.kwonlyargs + node.args.posonlyargs:
                    if a.annotation is not None:
                        mark(a.annotation)
        if isinstance(node, ast.AnnAssign):
            mark(node.annotation)
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            mark(node)
        if isinstance(node, ast.JoinedStr):
            mark(node)
    return skip


def mutants_of(path: Path) -> list[Mutant]:
    """Every mutant of one file, in source order."""
    text = path.read_text(encoding="utf-8")
    try:
        rel = str(path.resolve().relative_to(ROOT))
    except ValueError:  # a file outside the repository (the tests of this tool)
        rel = str(path)
    tree = ast.parse(text)
    lines = text.splitlines(keepends=True)
    starts = _offsets(text)
    skip = _skipped_nodes(tree)
    quiet = {i + 1 for i, ln in enumerate(lines) if "pragma: no mutate" in ln}
    out: list[Mutant] = []

    def at(node, end=False):
        if end:
            return _pos(lines, starts, node.end_lineno, node.end_col_offset)
        return _pos(lines, starts, node.lineno, node.col_offset)

    def add(line, a, b, new, what):
        if line not in quiet:
            out.append(Mutant(rel, line, a, b, new, what))

    for node in ast.walk(tree):
        if id(node) in skip or not hasattr(node, "lineno"):
            continue
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOP:
            _, old, new = _BINOP[type(node.op)]
            i = _find_token(text, at(node.left, True), at(node.right), old)
            if i >= 0:
                add(node.lineno, i, i + len(old), new, f"{old} -> {new}")
        elif isinstance(node, ast.AugAssign) and type(node.op) in _BINOP:
            _, old, new = _BINOP[type(node.op)]
            i = _find_token(text, at(node.target, True), at(node.value), old + "=")
            if i >= 0:
                add(node.lineno, i, i + len(old) + 1, new + "=", f"{old}= -> {new}=")
        elif isinstance(node, ast.Compare):
            left = node.left
            for op, right in zip(node.ops, node.comparators, strict=True):
                if type(op) in _CMP:
                    old, new = _CMP[type(op)]
                    i = _find_token(text, at(left, True), at(right), old)
                    if old == "in":  # not the "in" of "not in"
                        while i >= 0 and text[max(0, i - 4) : i].rstrip().endswith("not"):
                            i = _find_token(text, i + 2, at(right), old)
                    if i >= 0:
                        add(node.lineno, i, i + len(old), new, f"{old} -> {new}")
                left = right
        elif isinstance(node, ast.BoolOp):
            old, new = ("and", "or") if isinstance(node.op, ast.And) else ("or", "and")
            for left, right in zip(node.values, node.values[1:], strict=False):
                i = _find_token(text, at(left, True), at(right), old)
                if i >= 0:
                    add(node.lineno, i, i + len(old), new, f"{old} -> {new}")
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
            a, b = at(node), at(node.operand)
            if isinstance(node.operand, ast.Constant):
                continue  # a negative literal: the number mutation covers it
            what = "drop -" if isinstance(node.op, ast.USub) else "drop not"
            add(node.lineno, a, b, "", what)
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float, bool):
            v = node.value
            if isinstance(v, bool):
                new = repr(not v)
            elif isinstance(v, int):
                new = repr(v + 1)
            else:
                new = repr(v + 1.0)
            add(
                node.lineno,
                at(node),
                at(node, True),
                new,
                f"{text[at(node) : at(node, True)]} -> {new}",
            )
    good = []
    base = ast.dump(tree)
    for m in sorted(out, key=lambda m: (m.start, m.what)):
        try:
            changed = ast.dump(ast.parse(m.apply(text))) != base
        except SyntaxError:
            continue
        if changed:
            good.append(m)
    return good


# ------------------------------------------------------------------ selections
def selections() -> dict:
    with open(HERE / "selections.toml", "rb") as f:
        return tomllib.load(f)


def selection_mutants(name: str) -> tuple[list[Mutant], int]:
    """The (sampled) mutants of a selection, and how many the selection has in all."""
    sel = selections()[name]
    files = []
    for pattern in sel["modules"]:
        files += sorted(p for p in ROOT.glob(pattern) if p.name != "__init__.py")
    skip = sel.get("skip", [])
    files = [
        f
        for f in files
        if not any(fnmatch.fnmatch(str(f.relative_to(ROOT)), s) for s in skip)
    ]
    every = [m for f in files for m in mutants_of(f)]
    n = sel.get("sample")
    if n is None or n >= len(every):
        return every, len(every)
    picked = random.Random(sel.get("seed", 27)).sample(range(len(every)), n)
    return [every[i] for i in sorted(picked)], len(every)


def _scratch(worker: int, tag: str = "") -> Path:
    """A copy of the repository's files (tracked and untracked, not ignored), one per
    worker: two runs at once would share it (one run at a time)."""
    dest = Path(tempfile.gettempdir()) / f"condyle-mutants{tag}-{worker}"
    if dest.exists():
        shutil.rmtree(dest)
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


def _run_tests(where: Path, sel: dict, timeout: float) -> tuple[str, float]:
    # one kernel cache per worker, kept between runs (the copies keep the files' times,
    # so the cached kernels stay valid; a mutated kernel file runs interpreted)
    cache = Path(tempfile.gettempdir()) / f"{where.name}-numba"
    env = dict(os.environ, PYTHONPATH=str(where), NUMBA_CACHE_DIR=str(cache))
    env.pop("PYTEST_ADDOPTS", None)
    env["CONDYLE_TEST_WARMUP"] = "0"  # each test compiles what it uses, no more
    if sel.get("interpreted"):
        env["NUMBA_DISABLE_JIT"] = "1"
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        "-p",
        "no:randomly",
        "-n0",  # in this process (mutants run one per core already)
        *sel["tests"],
    ]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, cwd=where, env=env, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if r.returncode == 0:
        return "survived", dt
    if r.returncode == 1:
        return "killed", dt
    return f"error rc={r.returncode}", dt


def run(
    name: str,
    jobs: int,
    only: list[int] | None = None,
    recheck: bool = False,
    tag: str = "",
) -> Path:
    """Run the selection's mutants not run yet (``recheck``: run its survivors again,
    after tests were added; their records are replaced)."""
    sel = selections()[name]
    mutants, total = selection_mutants(name)
    todo = list(enumerate(mutants)) if only is None else [(i, mutants[i]) for i in only]
    OUT.mkdir(parents=True, exist_ok=True)
    out = OUT / f"{name}.jsonl"
    done = {}
    if out.exists():
        for line in out.read_text().splitlines():
            rec = json.loads(line)
            done[rec["key"]] = rec
    if recheck:
        todo = [(i, m) for i, m in todo if done.get(m.key, {}).get("state") == "survived"]
        keep = [r for k, r in done.items() if k not in {m.key for _, m in todo}]
        out.write_text("".join(json.dumps(r) + "\n" for r in keep))
    else:
        todo = [(i, m) for i, m in todo if m.key not in done]
    workers = [_scratch(w, tag) for w in range(max(1, min(jobs, len(todo) or 1)))]
    clean = []
    for w in workers:
        state, dt = _run_tests(w, sel, timeout=3600)
        if state != "survived":
            raise SystemExit(f"{name}: the test selection fails unmutated ({state})")
        clean.append(dt)
    timeout = 3 * max(clean) + 60
    print(
        f"{name}: {total} mutants, {len(mutants)} sampled, {len(todo)} to run; "
        f"clean run {max(clean):.1f} s",
        flush=True,
    )

    def one(job):
        w, (i, m) = job
        path = w / m.path
        text = path.read_text(encoding="utf-8")
        path.write_text(m.apply(text), encoding="utf-8")
        try:
            state, dt = _run_tests(w, sel, timeout)
        finally:
            path.write_text(text, encoding="utf-8")
        return i, m, state, dt

    free = list(workers)
    import threading

    lock = threading.Lock()

    def task(job):
        with lock:
            w = free.pop()
        try:
            return one((w, job))
        finally:
            with lock:
                free.append(w)

    with ThreadPoolExecutor(len(workers)) as pool, out.open("a") as f:
        for i, m, state, dt in pool.map(task, todo):
            rec = {
                "index": i,
                "key": m.key,
                "path": m.path,
                "line": m.line,
                "what": m.what,
                "state": state,
                "seconds": round(dt, 1),
            }
            f.write(json.dumps(rec) + "\n")
            f.flush()
            print(f"{i:4d} {state:9s} {m.path}:{m.line} {m.what}", flush=True)
    for w in workers:
        shutil.rmtree(w, ignore_errors=True)
    return out


def show(name: str, index: int) -> str:
    m = selection_mutants(name)[0][index]
    text = (ROOT / m.path).read_text(encoding="utf-8")
    return "".join(
        difflib.unified_diff(
            text.splitlines(keepends=True),
            m.apply(text).splitlines(keepends=True),
            m.path,
            m.path + " (mutant)",
            n=2,
        )
    )


def report() -> str:
    """Per selection: mutants run (of all), killed, survivors by their class in
    ``survivors.toml`` (equivalent; equivalent in effect; real or not classified yet,
    the meaningful ones), and the meaningful share of the non-equivalent mutants."""
    classified = {}
    if (HERE / "survivors.toml").exists():
        with open(HERE / "survivors.toml", "rb") as f:
            classified = tomllib.load(f).get("survivor", {})
    rows = [
        "selection | mutants run (of all) | killed | survived | equivalent | in effect "
        "| meaningful survivors",
        "---|---|---|---|---|---|---",
    ]
    for name in selections():
        out = OUT / f"{name}.jsonl"
        if not out.exists():
            continue
        recs = [json.loads(line) for line in out.read_text().splitlines()]
        _, total = selection_mutants(name)
        surv = [r for r in recs if r["state"] == "survived"]
        cls = [classified.get(r["key"], {}).get("class") for r in surv]
        eq, eff = cls.count("equivalent"), cls.count("in effect")
        real = len(surv) - eq - eff
        pct = 100.0 * real / max(1, len(recs) - eq - eff)
        rows.append(
            f"{name} | {len(recs)} of {total} | {len(recs) - len(surv)} | {len(surv)} "
            f"| {eq} | {eff} | {real} ({pct:.1f}%)"
        )
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.mutation.mutate")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("list")
    p.add_argument("selection")
    p = sub.add_parser("run")
    p.add_argument("selection")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--only", type=int, nargs="*")
    p.add_argument("--recheck", action="store_true", help="run the survivors again")
    p.add_argument("--tag", default="", help="scratch folders of their own (a 2nd run)")
    p = sub.add_parser("show")
    p.add_argument("selection")
    p.add_argument("index", type=int)
    sub.add_parser("report")
    a = ap.parse_args(argv)
    if a.cmd == "list":
        ms, total = selection_mutants(a.selection)
        for i, m in enumerate(ms):
            print(f"{i:4d} {m.path}:{m.line} {m.what}")
        print(f"{len(ms)} of {total} mutants")
    elif a.cmd == "run":
        print(run(a.selection, a.jobs, a.only, a.recheck, a.tag))
    elif a.cmd == "show":
        print(show(a.selection, a.index))
    else:
        print(report())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
