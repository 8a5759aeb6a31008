"""The stage cache: values keyed by their inputs and the code version."""

import json

from condyle.paper import cache as cache_mod
from condyle.paper.cache import StageCache


def test_value_reused_for_the_same_key_and_recomputed_for_another(tmp_path):
    c = StageCache(tmp_path)
    calls = []

    def compute():
        calls.append(1)
        return {"x": [1.0, 2.0]}

    k1 = c.key("a", 1)
    assert c.get("stage", k1, compute) == ({"x": [1.0, 2.0]}, False)
    assert c.get("stage", k1, compute) == ({"x": [1.0, 2.0]}, True)
    assert len(calls) == 1
    k2 = c.key("a", 2)
    assert k2 != k1
    assert c.get("stage", k2, compute)[1] is False and len(calls) == 2


def test_key_includes_file_contents_and_code_version(tmp_path, monkeypatch):
    f = tmp_path / "mesh.ply"
    f.write_bytes(b"one")
    k1 = StageCache.key(f)
    f.write_bytes(b"two")
    assert StageCache.key(f) != k1
    k2 = StageCache.key(f)
    monkeypatch.setattr(cache_mod, "code_version", lambda: "9.9.9+other")
    assert StageCache.key(f) != k2  # a cache written by another version is stale


def test_corrupt_entry_is_recomputed(tmp_path):
    c = StageCache(tmp_path)
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / "stage.json").write_text("{not json")
    assert c.load("stage", "k") is None
    value, reused = c.get("stage", "k", lambda: 3)
    assert (value, reused) == (3, False)
    assert json.loads((tmp_path / "cache" / "stage.json").read_text()) == {
        "key": "k",
        "value": 3,
    }
