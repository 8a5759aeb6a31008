"""The local geometry of a point cloud (the steps :mod:`condyle.anatomy.points`
describes): neighbourhoods, local planes, outliers, consistently oriented normals, and
points moved onto a section plane."""

from __future__ import annotations

import math

import numpy as np

from condyle._typing import FloatArray

K_NEIGHBOURS = 16


def _onto_plane(p: FloatArray, nrm: FloatArray, d: FloatArray, n: FloatArray):
    """Points at signed distances ``d`` from a plane (unit normal ``n``) moved onto it
    along their tangent planes' steepest direction towards it; points whose tangent
    plane is within 30 degrees of the section plane (they graze it) are dropped."""
    t = n[None, :] - (nrm @ n)[:, None] * nrm  # n projected onto each tangent plane
    tn = np.linalg.norm(t, axis=1)
    ok = tn >= 0.5
    u = t[ok] / tn[ok, None]
    s = -d[ok] / (u @ n)
    return p[ok] + s[:, None] * u


def _neighbours(points: FloatArray, k: int):
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    d, i = tree.query(points, k + 1)
    return tree, d[:, 1:], i[:, 1:]


def _local_planes(points: FloatArray, idx: np.ndarray, with_self: bool):
    """(centres, unit normals, eigenvalues ascending) of each point's neighbourhood."""
    nb = points[idx]
    if with_self:
        nb = np.concatenate([points[:, None, :], nb], axis=1)
    c = nb.mean(axis=1)
    d = nb - c[:, None, :]
    cov = np.einsum("nki,nkj->nij", d, d) / nb.shape[1]
    lam, vec = np.linalg.eigh(cov)
    return c, vec[:, :, 0], lam


def _outliers(points: FloatArray) -> np.ndarray:
    """Mask of the outliers (module docstring)."""
    k = min(K_NEIGHBOURS, len(points) - 1)
    _, d, idx = _neighbours(points, k)
    dk = d[:, -1]
    isolated = dk > 3.0 * np.median(dk[idx], axis=1)
    c, n, _ = _local_planes(points, idx, with_self=False)
    dist = np.abs(((points - c) * n).sum(axis=1))
    sd = 1.4826 * float(np.median(dist))
    return isolated | (dist > max(5.0 * sd, 1.0))


def _orient(points: FloatArray, normals: FloatArray, idx: np.ndarray) -> FloatArray:
    """Normals flipped to a consistent, outward orientation (module docstring)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import (
        breadth_first_order,
        connected_components,
        minimum_spanning_tree,
    )

    n_pts = len(points)
    k = min(8, idx.shape[1])
    rows = np.repeat(np.arange(n_pts), k)
    cols = idx[:, :k].ravel()
    w = 1.0 - np.abs((normals[rows] * normals[cols]).sum(axis=1)) + 1e-6
    g = coo_matrix((w, (rows, cols)), shape=(n_pts, n_pts)).tocsr()
    g = g.maximum(g.T)
    tree = minimum_spanning_tree(g)
    tree = tree + tree.T
    n_comp, labels = connected_components(tree, directed=False)
    centre = points.mean(axis=0)
    far = np.linalg.norm(points - centre, axis=1)
    nl = normals.tolist()
    for c in range(n_comp):
        members = np.flatnonzero(labels == c)
        root = int(members[np.argmax(far[members])])
        if normals[root] @ (points[root] - centre) < 0:
            nl[root] = [-v for v in nl[root]]
        order, pred = breadth_first_order(tree, root, directed=False)
        # parents come before their children in breadth-first order: flip a child
        # whose normal disagrees with its parent's (already oriented) one
        for node, par in zip(order[1:].tolist(), pred[order[1:]].tolist(), strict=True):
            a, b = nl[node], nl[par]
            if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < 0.0:
                nl[node] = [-a[0], -a[1], -a[2]]
    out = np.asarray(nl)
    return out


def _surrounds(d: FloatArray, n: FloatArray, max_gap_deg: float = 60.0) -> bool:
    """True when the in-plane offsets ``d`` go round their centre (an end of the bone,
    open or capped: a loop or a disc of points), with no angular gap over
    ``max_gap_deg``."""
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ang = np.sort(np.arctan2(d @ e2, d @ e1))
    gaps = np.diff(np.r_[ang, ang[0] + 2.0 * math.pi])
    return math.degrees(float(gaps.max())) <= max_gap_deg
