"""Same input, same bits: fits, solves (both modes), study tables and reports do not
depend on batch size, order, memory alignment, worker count or process."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.fitting import fit_ellipses
from condyle.model import load_model
from condyle.solver import solve_batch

ROOT = repo_root()


def _arcs(n=240, seed=1):
    rng = np.random.default_rng(seed)
    sets = []
    for i in range(n):
        m = int(rng.integers(20, 200))
        t0 = rng.uniform(0, 6)
        t = np.sort(rng.uniform(t0, t0 + rng.uniform(0.6, 3.0), m))
        a, b = rng.uniform(18, 30), rng.uniform(10, 18)
        p = np.c_[a * np.cos(t), b * np.sin(t)] + rng.normal(
            0, rng.uniform(0.0, 0.5), (m, 2)
        )
        if i % 4 == 0:  # outliers: the robust path
            p[::9] += rng.normal(0, 3, p[::9].shape)
        sets.append(p)
    return sets


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _fit_digest(sets) -> str:
    b = fit_ellipses(sets)
    return _digest(b.params, b.cov, np.asarray(b.status), np.asarray(b.rms))


def test_fits_bit_identical_over_batching_order_and_alignment():
    sets = _arcs()
    ref = fit_ellipses(sets)
    for k in (1, 3, 7, 64):
        parts = [fit_ellipses(sets[i : i + k]) for i in range(0, len(sets), k)]
        p = np.concatenate([x.params for x in parts])
        c = np.concatenate([x.cov for x in parts])
        assert _digest(p, c) == _digest(ref.params, ref.cov), k
    rev = fit_ellipses(sets[::-1])
    assert _digest(rev.params[::-1], rev.cov[::-1]) == _digest(ref.params, ref.cov)
    shifted = []
    for p in sets:  # the same values at another address (8 bytes off)
        buf = np.empty(2 * len(p) + 1)
        buf[1:] = p.ravel()
        shifted.append(buf[1:].reshape(-1, 2))
    assert _fit_digest(shifted) == _fit_digest(sets)


def _models():
    base = load_model(ROOT / "studies" / "models" / "knee_a.toml")
    out = []
    for i in range(12):
        out.append(
            base.with_params(
                **{"lateral.a_mm": 24.0 + 0.3 * i, "medial.theta_deg": -4.0 + 0.7 * i}
            )
        )
    return out


def _lig_models():
    base = load_model(ROOT / "studies" / "models" / "lenhart2015.toml")
    return [
        base.with_params(**{"ligament_groups.ACLam.slack_scale": 0.98 + 0.01 * i})
        for i in range(5)
    ]


def _kin_digest(batch) -> str:
    return _digest(
        *(batch.raw[k] for k in sorted(batch.raw) if isinstance(batch.raw[k], np.ndarray))
    )


@pytest.mark.parametrize("models", [_models, _lig_models], ids=["paper", "ligament"])
def test_solves_bit_identical_over_batching_and_order(models):
    ms = models()
    flex = np.arange(0.0, 91.0, 3.0)
    ref = solve_batch(ms, flex)
    one = [solve_batch([m], flex) for m in ms]
    rev = solve_batch(ms[::-1], flex)
    keys = [k for k in sorted(ref.raw) if isinstance(ref.raw[k], np.ndarray)]
    assert "q" in keys and "status" in keys
    for k in keys:
        a = ref.raw[k]
        b = np.concatenate([x.raw[k] for x in one])
        assert a.tobytes() == b.tobytes(), k
        assert a.tobytes() == np.ascontiguousarray(rev.raw[k][::-1]).tobytes(), k


def test_fits_and_solves_bit_identical_in_another_process():
    code = textwrap.dedent(
        """
        import sys
        sys.path.insert(0, {!r})
        import test_determinism as T
        from condyle.solver import solve_batch
        import numpy as np
        print(T._fit_digest(T._arcs()))
        print(T._kin_digest(solve_batch(T._models(), np.arange(0.0, 91.0, 3.0))))
        """.format(str(ROOT / "tests"))
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out[0] == _fit_digest(_arcs())
    assert out[1] == _kin_digest(solve_batch(_models(), np.arange(0.0, 91.0, 3.0)))


def test_study_tables_identical_over_workers_and_batch_size(tmp_path):
    from condyle.study import load_results, load_study, run_study

    body = textwrap.dedent(
        f"""
        name = "det"
        seed = 4
        [model]
        file = "{ROOT / "studies/models/knee_a.toml"}"
        [flexion]
        range_deg = [0, 60, 5]
        [design]
        kind = "lhs"
        n = 24
        [parameters]
        "lateral.a_mm" = {{ delta = 1.0 }}
        "medial.yc_mm" = {{ delta = 1.0 }}
        [run]
        batch_size = BS
        """
    )
    tables = []
    for bs, workers in ((1, 1), (5, 1), (5, 2), (24, 2)):
        p = tmp_path / f"s{bs}_{workers}.toml"
        p.write_text(body.replace("BS", str(bs)))
        res = run_study(
            load_study(p), output=tmp_path / f"r{bs}_{workers}", workers=workers
        )
        tables.append(load_results(res.folder))
    for t in tables[1:]:
        pd.testing.assert_frame_equal(t, tables[0], check_exact=True)


def test_paper_report_identical_over_runs(tmp_path):
    """The reduced paper study twice into fresh folders: the same report and summary
    (but the elapsed time)."""
    from condyle.paper import run_paper_study
    from tests.paper._paper_study import write_study

    study = write_study(tmp_path)
    a = run_paper_study(study, output=tmp_path / "a", progress=False)
    b = run_paper_study(study, output=tmp_path / "b", progress=False)

    def clean(s):
        s = dict(s)
        s.pop("seconds", None)
        return json.loads(json.dumps(s, default=str))

    assert clean(a["summary"]) == clean(b["summary"])
    import re

    def report(folder):
        text = (folder / "report.md").read_text().replace(str(folder), "")
        return re.sub(r"in [0-9.]+ s\.", "in T s.", text)  # the elapsed time

    assert report(tmp_path / "a") == report(tmp_path / "b")
