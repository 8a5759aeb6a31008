"""One cache for the paper study's stages: JSON values keyed by a hash of their inputs.

A key hashes every input that changes a stage's result (file contents, settings, the
keys of the stages it depends on) together with :func:`condyle._provenance.code_version`
(the package version and git revision) and the kernels' mode, so a result computed by
another version of the code, or by the interpreted kernels of a fresh installation, is
never reused: it is recomputed and overwritten.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from condyle._provenance import code_version

__all__ = ["StageCache", "jsonable"]

log = logging.getLogger(__name__)


def jsonable(o: Any) -> Any:
    """``json.dumps`` default for numpy arrays and scalars."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.floating | np.integer):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o).__name__)


class StageCache:
    """Stage results in ``<folder>/cache/<stage>.json`` as ``{"key": ..., "value": ...}``."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder) / "cache"

    @staticmethod
    def key(*parts: Any) -> str:
        """SHA-256 of the parts (a ``Path`` contributes its file's bytes), the code
        version and which kernel families run interpreted in this context (interpreted
        kernels agree with the compiled ones to ~1e-13, not bit for bit: a value
        computed on a fresh installation is not reused once they are compiled)."""
        from condyle._numba import FAMILIES, mode

        h = hashlib.sha256(code_version().encode())
        h.update(json.dumps({f: mode(f) for f in FAMILIES}, sort_keys=True).encode())
        for p in parts:
            if isinstance(p, Path):
                h.update(p.read_bytes())
            else:
                h.update(json.dumps(p, sort_keys=True, default=str).encode())
        return h.hexdigest()

    def _path(self, stage: str) -> Path:
        return self.folder / f"{stage}.json"

    def load(self, stage: str, key: str) -> Any | None:
        """The cached value of a stage, or ``None`` if absent, stale or unreadable."""
        path = self._path(stage)
        if not path.is_file():
            return None
        try:
            d = json.loads(path.read_text())
        except json.JSONDecodeError:
            log.warning("%s: unreadable cache entry, recomputing", path)
            return None
        return d["value"] if d.get("key") == key else None

    def store(self, stage: str, key: str, value: Any) -> None:
        """Write a stage's value (atomically: a cache entry is complete or absent)."""
        path = self._path(stage)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"key": key, "value": value}, default=jsonable))
        tmp.replace(path)

    def get(self, stage: str, key: str, compute: Callable[[], Any]) -> tuple[Any, bool]:
        """``(value, reused)``: the cached value, or ``compute()`` stored under ``key``."""
        value = self.load(stage, key)
        if value is not None:
            return value, True
        value = compute()
        self.store(stage, key, value)
        return self.load(stage, key), False
