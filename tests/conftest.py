"""Shared test configuration: hypothesis profiles, Agg backend."""

import os

import matplotlib
import pytest

matplotlib.use("Agg")

# commands compile their kernels in-process during the tests (no background compiles,
# no interpreted first runs); tests/test_coldstart.py tests the cold-start policy itself
os.environ.setdefault("CONDYLE_KERNELS", "compiled")

try:
    from hypothesis import HealthCheck, settings

    settings.register_profile(
        "ci",
        max_examples=50,
        deadline=None,
        derandomize=True,  # CI runs the same examples every time; "dev" explores
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow],
    )
    settings.register_profile("dev", max_examples=300, deadline=None)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # hypothesis is a test extra; property tests skip without it
    pass


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist starts its workers
def pytest_sessionstart(session):
    """On a fresh installation, compile the kernel families in parallel processes
    before the tests (``condyle warmup``), instead of one after the other inside the
    tests that first need them."""
    if os.environ.get("CONDYLE_TEST_WARMUP", "1") != "1":
        return
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return  # the controller compiled them before it started the workers
    from condyle import _numba

    todo = [f for f in _numba.FAMILIES if not _numba.kernels_ready(f)]
    if todo:
        from condyle.cli import main

        main(["warmup", "--jobs", "2"])


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def knee_a_geometry():
    """The shipped MRI knee, extracted once per session."""
    from condyle._paths import repo_root
    from condyle.anatomy import extract_knee

    root = repo_root()
    return extract_knee(
        root / "meshes" / "mskt_kneeA_R_femur_bone.ply",
        root / "meshes" / "mskt_kneeA_R_tibia_bone.ply",
    )
