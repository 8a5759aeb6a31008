"""Running a study: batches of cases over any ``concurrent.futures.Executor``, results
streamed to Parquet part files, resumable.

Results folder::

    manifest.json      study hash, resolved study, seed, package versions, git revision
    study.toml         a copy of the study file
    parts/part-NNNNNN.parquet   one file per batch of cases, written atomically

The case list is cut into batches of ``batch_size`` consecutive cases (a property of the
study, not of the machine), so batch ``k`` always holds the same cases: a part file
present means its cases are done. Running a study into a folder that holds the same
study resumes it (finished batches are skipped); a different study is refused.

Results are a tidy long table, one row per case and flexion frame: ``case_id``,
``param_<dotted name>`` for each varied parameter, ``varied_parameter`` and ``level``
(one-at-a-time designs), ``case_seed``, ``flexion_deg`` (and ``time_s`` for a measured
trajectory), the kinematic outputs with units, ``status`` (of the frame) and
``case_status`` / ``error`` (``"error"`` with the exception text when the case could not
be built or solved; such a case never stops the study).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from condyle.study.designs import Design, make_design
from condyle.study.spec import StudySpec
from condyle.study.store import (
    folder_lock,
    load_results,
    part_ok,
    part_path,
    prepare_folder,
    study_status,
    write_part,
)
from condyle.study.task import solve_cases

__all__ = ["StudyResult", "load_results", "run_study", "study_status"]

log = logging.getLogger(__name__)

SERIAL_FRAMES = 100_000  # at ~100k frames/s: a second of work


def default_batch_size(n_cases: int) -> int:
    """Cases per batch when the study does not say: about 16 batches, 1..256 cases."""
    return int(min(256, max(1, math.ceil(n_cases / 16))))


# ------------------------------------------------------------------------- running
@dataclass
class StudyResult:
    """What :func:`run_study` did."""

    folder: Path
    n_cases: int
    n_batches: int
    batches_run: int
    batches_skipped: int
    seconds: float

    def dataframe(self, columns: list[str] | None = None):
        """The full results table."""
        return load_results(self.folder, columns)

    def manifest(self) -> dict:
        """The study folder's manifest (design, parameters, the study file)."""
        return json.loads((Path(self.folder) / "manifest.json").read_text())

    def summary(self):
        """One row per case: parameters, status, failed frames, ranges of internal
        rotation and adduction (:func:`condyle.study.report.summary_table`)."""
        from condyle.study.report import summary_table

        return summary_table(self.dataframe(), self.manifest()["parameters"])

    def plot(self, output: str = "internal_rotation_deg"):
        """The study in one call: for a one-at-a-time study, ``output`` against flexion
        with one curve per level and parameter; for the other designs, the
        sensitivity indices against flexion. Returns the figure."""
        from condyle.study import report

        man = self.manifest()
        df = self.dataframe()
        if output not in report.ANGLES:
            raise ValueError(f"output must be one of {sorted(report.ANGLES)}")
        if man["design"] == "oat":
            return report.plot_oat(df, man["parameters"], output)
        sens = report.sensitivity_table(df, man)
        if not len(sens) or not (sens["index"] != "incomplete").any():
            raise ValueError(f"{self.folder}: too few finished cases for sensitivities")
        return report.plot_sensitivity(sens)

    def _repr_html_(self) -> str:
        from condyle._display import frame_html, table

        man = self.manifest()
        st = study_status(self.folder)
        rows = [
            ("design", man["design"]),
            ("parameters", ", ".join(man["parameters"])),
            ("cases", f"{st['done']} of {st['n_cases']} done, {st['failed']} failed"),
            ("batches", f"{self.batches_run} run, {self.batches_skipped} resumed"),
            ("time (s)", self.seconds),
            ("folder", str(self.folder)),
        ]
        head = table(rows, caption=f"study {man['name']}")
        s = self.summary()
        keep = ["case_id", *[c for c in s.columns if c.startswith("param_")]]
        keep += ["varied_parameter", "case_status", "frames_failed"]
        keep += ["internal_rotation_range_deg", "adduction_range_deg", "error"]
        s = s[[c for c in keep if c in s.columns]]
        return head + frame_html(s, "cases", max_rows=10)


def _pin_threads() -> None:
    for v in (
        "OMP_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
        "NUMBA_NUM_THREADS",
    ):
        os.environ.setdefault(v, "1")


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """A process pool (``workers`` processes) or a Dask executor for ``scheduler``
    (``"local"`` for a LocalCluster on this machine, or ``tcp://host:port``). Returns
    ``(executor, closer)``."""
    if scheduler:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ImportError(
                "running on Dask needs dask.distributed: pip install 'condyle[dask]'"
            ) from None
        if scheduler == "local":
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            client = Client(cluster)

            def close():
                client.close()
                cluster.close()
        else:
            client = Client(scheduler)

            def close():
                client.close()

        return client.get_executor(), close
    _pin_threads()
    ex = cf.ProcessPoolExecutor(
        max_workers=workers or os.cpu_count() or 1, initializer=_pin_threads
    )
    return ex, lambda: ex.shutdown(wait=True, cancel_futures=True)


class _Batches:
    """Batch ``k`` of a study: its cases and the arguments of :func:`solve_cases`."""

    def __init__(self, spec: StudySpec, design: Design, batch_size: int) -> None:
        self.spec, self.design, self.bs = spec, design, batch_size
        self.flex = np.asarray(spec.flexion_deg, float)

    def cases_in(self, k: int) -> int:
        return min((k + 1) * self.bs, self.design.n_cases) - k * self.bs

    def payload(self, k: int) -> tuple:
        d = self.design
        lo, hi = k * self.bs, min((k + 1) * self.bs, d.n_cases)
        return (
            self.spec.base_model,
            list(d.names),
            d.values[lo:hi],
            list(range(lo, hi)),
            list(d.varied[lo:hi]),
            d.level[lo:hi],
            d.seeds[lo:hi],
            self.flex,
            self.spec.time_s,
            self.spec.loads,
        )


class _Progress:
    """Cases done: a tqdm bar on a terminal (none, and no carriage returns, when stderr
    is redirected to a log), a log line per batch, or a callback."""

    def __init__(self, name: str, total: int, progress) -> None:
        self.name, self.total, self.progress = name, total, progress
        self.bar = None
        self.done = 0

    def start(self, done: int) -> None:
        self.done = done
        if self.progress is True:
            from tqdm import tqdm

            self.bar = tqdm(
                total=self.total,
                initial=done,
                unit="case",
                desc=self.name,
                dynamic_ncols=True,
                disable=None,  # disabled when stderr is not a terminal
            )

    def advance(self, k: int, n: int) -> None:
        self.done += n
        log.info("%s: batch %d done, %d of %d cases", self.name, k, self.done, self.total)
        if self.bar is not None:
            self.bar.update(n)
        elif callable(self.progress):
            self.progress(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _run_parallel(todo, batches: _Batches, done, executor, workers, scheduler) -> None:
    """Submit the batches (at most two per worker in flight), record each as it ends."""
    close = None
    if executor is None:
        executor, close = make_executor(workers, scheduler)
    try:
        limit = 2 * max(1, workers or os.cpu_count() or 1)
        pending: dict[cf.Future, int] = {}
        queue = list(todo)
        while queue or pending:
            while queue and len(pending) < limit:
                k = queue.pop(0)
                pending[executor.submit(solve_cases, *batches.payload(k))] = k
            finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                k = pending.pop(fut)
                done(k, fut.result())
    finally:
        if close is not None:
            close()


def run_study(
    spec: StudySpec,
    executor: cf.Executor | None = None,
    progress=None,
    *,
    output: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    allow_version_mismatch: bool = False,
) -> StudyResult:
    """Run (or resume) a study.

    Parameters
    ----------
    spec : StudySpec
        From :func:`condyle.study.load_study`.
    executor : concurrent.futures.Executor, optional
        Where batches run. Default: a local process pool (``workers`` processes, all
        cores by default), or Dask when ``scheduler`` is given; a study of at most
        100,000 frames (about a second of work) runs in this process unless ``workers``
        is given, as does ``workers=1``.
    progress : bool or callable, optional
        True for a progress bar (cases done, rate, ETA) on stderr; a callable is called
        as ``progress(done_cases, total_cases)`` after each batch.
    output : path, optional
        Results folder (default: the study's ``output``, else ``results/<name>``).
    allow_version_mismatch : bool
        Resume a folder written by another condyle version or git revision (refused by
        default with ``StudyError``; an allowed resume is recorded in the manifest).
    """
    design = make_design(spec)
    out = Path(output or spec.output or Path("results") / spec.name)
    with folder_lock(out):
        return _run_locked(
            spec,
            design,
            out,
            executor,
            progress,
            workers,
            scheduler,
            allow_version_mismatch,
        )


def _run_locked(
    spec, design, out, executor, progress, workers, scheduler, allow_version_mismatch
) -> StudyResult:
    bs = spec.batch_size or default_batch_size(design.n_cases)
    manifest = prepare_folder(spec, out, design, bs, allow_version_mismatch)
    n_batches = int(manifest["n_batches"])
    todo = []
    for k in range(n_batches):
        p = part_path(out, k)
        if part_ok(p):
            continue
        if p.exists():
            log.warning("%s: checksum mismatch (a corrupt part): recomputed", p)
            p.unlink()
        todo.append(k)
    skipped = n_batches - len(todo)
    batches = _Batches(spec, design, bs)
    tracker = _Progress(spec.name, design.n_cases, progress)
    tracker.start(sum(batches.cases_in(k) for k in range(n_batches) if k not in todo))
    t0 = time.perf_counter()

    def done(k, df):
        write_part(df, part_path(out, k))
        tracker.advance(k, batches.cases_in(k))

    # small studies run in this process unless workers are asked for: starting a
    # pool (and loading the compiled kernels in every worker) costs ~1-2 s
    small = (
        sum(batches.cases_in(k) for k in todo) * len(spec.flexion_deg) <= SERIAL_FRAMES
    )
    serial = (
        executor is None
        and scheduler is None
        and (
            workers == 1
            or len(todo) <= 1
            or (workers or os.cpu_count() or 1) == 1
            or (workers is None and small)
        )
    )
    try:
        if serial:
            for k in todo:
                done(k, solve_cases(*batches.payload(k)))
        else:
            _run_parallel(todo, batches, done, executor, workers, scheduler)
    finally:
        tracker.close()
    return StudyResult(
        folder=out,
        n_cases=design.n_cases,
        n_batches=n_batches,
        batches_run=len(todo),
        batches_skipped=skipped,
        seconds=time.perf_counter() - t0,
    )
