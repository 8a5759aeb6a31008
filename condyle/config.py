"""Run-time switches.

``strict``: when True, functions run extra invariant checks on their own outputs
(e.g. that a fitted ellipse is canonical, that a solved frame satisfies its equations).
The test suite switches it on in ``tests/conftest.py``; it is off for speed otherwise.
"""

from __future__ import annotations

strict = False

__all__ = ["strict"]
