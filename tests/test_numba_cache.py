"""The kernel cache after a source change: :func:`condyle._numba.purge_stale` removes a
family's cached kernels when a marker or source stamp of other sources is all there is
(numba checks a cached function against its own file only)."""

from __future__ import annotations

from condyle import _numba


def _fake_cache(root, family, stale_hash, kind="ready"):
    sub = root / "solver_0123"
    sub.mkdir()
    kept = sub / "_ellipse_kernels.fit-10.py311.nbi"
    gone = [
        sub / "_sliding.solve_path-900.py311.nbi",
        sub / "_patella.reduce-8.py311.nbc",
    ]
    for f in (kept, *gone):
        f.write_text("x")
    stale = root / f"condyle-kernels-{family}-{stale_hash}.{kind}"
    stale.write_text("compiled\n")
    shared = root / "condyle-kernels-solver-feedbeef.ready"  # shares _kernels.py
    shared.write_text("compiled\n")
    return kept, gone, stale, shared


def test_stale_family_cache_is_purged(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    kept, gone, stale, shared = _fake_cache(tmp_path, "sliding", "0000000000000000")
    assert _numba.purge_stale("sliding")
    assert kept.exists()
    assert not any(f.exists() for f in gone)
    assert not stale.exists()
    assert not shared.exists()  # its _kernels.py cache went too: it compiles again
    assert not _numba.purge_stale("sliding")  # nothing stale is left


def test_current_marker_keeps_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    _, gone, stale, _ = _fake_cache(tmp_path, "sliding", "0000000000000000")
    _numba.mark_ready("sliding")
    assert not _numba.purge_stale("sliding")
    assert all(f.exists() for f in gone) and stale.exists()


def test_kernels_compiled_lazily_are_purged_by_their_source_stamp(tmp_path, monkeypatch):
    """No warm-up ever ran (no marker): the stamp that the import of the old sources
    wrote is what tells the new sources that the cache is not theirs. (Found when a
    constant of solver/_patella_layout.py changed and the cached patella kernels kept
    the old one: every ligament-knee frame with a patella failed at its start.)"""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    kept, gone, stale, _ = _fake_cache(tmp_path, "sliding", "0000000000000000", "source")
    assert _numba.purge_stale("sliding")
    assert kept.exists()
    assert not any(f.exists() for f in gone) and not stale.exists()


def test_the_import_stamps_its_sources_and_keeps_its_own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    _numba.stamp_sources("sliding")
    stamp = _numba.source_stamp("sliding")
    assert stamp.is_file() and _numba._source_hash("sliding") in stamp.name
    _, gone, _, _ = _fake_cache(tmp_path, "sliding", "0000000000000000", "source")
    assert not _numba.purge_stale("sliding")  # compiled since these sources' import
    assert all(f.exists() for f in gone)
