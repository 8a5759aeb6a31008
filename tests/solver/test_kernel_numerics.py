"""Numerical building blocks of the compiled solver: the stability eigenvalue (cold,
warm-started and by perturbation) and the stiffness reported at converged frames."""

import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.model import model_from_geometry
from condyle.solver import _kernels as K
from condyle.solver import solve_batch
from condyle.solver.solve import pack_model

ROOT = repo_root()


def _random_symmetric(rng, n, eig):
    qm, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (qm * eig) @ qm.T


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_min_eigenvalue_cold_matches_lapack(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        eig = rng.uniform(-5.0, 200.0, size=n)
        a = _random_symmetric(rng, n, eig)
        m, v, w = np.empty((6, 6)), np.empty((5, 5)), np.empty((5, 5))
        got = K._min_eig_sym_warm(a, n, m, v, w, False)
        assert got == pytest.approx(
            np.linalg.eigvalsh(a)[0], abs=1e-9 * np.abs(eig).max()
        )
        if n > 1:
            # v holds the eigenvectors to the accuracy at which the iteration stops
            # (off-diagonal below 1e-5 of the scale, where the second-order estimate
            # of the smallest eigenvalue is exact to rounding): v^T a v is diagonal
            d = v[:n, :n].T @ a @ v[:n, :n]
            off = np.abs(d - np.diag(np.diag(d))).max()
            assert off < 2e-5 * np.linalg.norm(eig)


def test_min_eigenvalue_warm_start_along_a_path():
    """Warm-started from the previous matrix's eigenvectors, the answer is the same as
    a cold start, including through near-degenerate and crossing eigenvalues."""
    rng = np.random.default_rng(7)
    n = 5
    q0, _ = np.linalg.qr(rng.normal(size=(n, n)))
    gen = rng.normal(size=(n, n))
    gen = gen - gen.T  # rotates the eigenvectors slowly along the path
    m, v, w = np.empty((6, 6)), np.empty((5, 5)), np.empty((5, 5))
    warm = False
    for s in np.linspace(0.0, 1.0, 200):
        # two eigenvalues cross at s = 0.5 (degenerate there)
        eig = np.array([10.0 + 20.0 * s, 20.0 - 20.0 * s + 10.0, 50.0, 80.0, 400.0])
        rot = _expm_skew(0.3 * s * gen)
        qs = rot @ q0
        a = (qs * eig) @ qs.T
        got = K._min_eig_sym_warm(a, n, m, v, w, warm)
        warm = True
        assert got == pytest.approx(eig.min(), rel=1e-10, abs=1e-9)


def test_min_eigenvalue_perturbation_exit_is_accurate():
    """A nearly diagonal matrix (the warm-started case) takes the second-order exit;
    its answer still agrees with LAPACK to 1e-12 of the matrix scale."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        d = np.sort(rng.uniform(1.0, 500.0, size=5))
        e = rng.normal(size=(5, 5)) * 1e-6 * d.max()
        a = np.diag(d) + (e + e.T) / 2
        m, v, w = np.empty((6, 6)), np.eye(5), np.empty((5, 5))
        got = K._min_eig_sym_warm(a, 5, m, v, w, True)
        assert abs(got - np.linalg.eigvalsh(a)[0]) < 1e-12 * d.max()


def _expm_skew(s):
    """exp of a skew-symmetric matrix (an exact rotation) by eigendecomposition."""
    vals, vecs = np.linalg.eig(s)
    return (vecs @ np.diag(np.exp(vals)) @ np.linalg.inv(vecs)).real


def test_reported_stiffness_is_that_of_the_converged_state():
    """The minimum stiffness of each solved frame equals the stability test evaluated
    afresh at the returned state (the derivatives are those of the converged point,
    not of the last Newton linearisation)."""
    from condyle.anatomy import extract_knee

    g = extract_knee(
        str(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply"),
        str(ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply"),
    )
    model = model_from_geometry(g)
    flex = np.arange(0.0, 91.0, 3.0)
    kb = solve_batch([model], flex)
    raw = kb.raw
    p = pack_model(model)
    checked = 0
    for f in range(len(flex)):
        if raw["status"][0, f] != K.ST_OK:
            continue
        out = K.make_out(0)
        K.prepare_out(p, out)
        lam = raw["lam"][0, f].copy()
        act = raw["active"][0, f].copy()
        K.evaluate(
            p,
            math.radians(flex[f]),
            raw["q"][0, f].copy(),
            lam,
            np.zeros(1),
            raw["delta"][0, f].copy(),
            act,
            True,
            out,
        )
        stable, kmin = K.stability(p, lam, act, out, 0, K.make_stability_ws())
        assert stable
        assert raw["kmin"][0, f] == pytest.approx(kmin, rel=1e-9)
        checked += 1
    assert checked > 20


def test_borrowed_views_refuse_non_contiguous_arrays():
    """The hot path works on views rebuilt from data pointers; a strided array would be
    read wrongly, so it is refused."""
    a = np.zeros((4, 6))
    assert K._borrow(a).shape == (4, 6)
    with pytest.raises(ValueError, match="C-contiguous"):
        K._borrow(a[:, ::2])
    with pytest.raises(ValueError, match="C-contiguous"):
        K._borrow_int(np.zeros((3, 4), np.int64).T)
