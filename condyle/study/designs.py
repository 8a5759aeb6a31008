"""Designs: the list of cases of a study.

Every design returns a :class:`Design`: ``values`` (n_cases x n_params, in the order of
``spec.parameters``) plus, per case, the varied parameter and level index (one-at-a-time
designs) and a per-case seed from ``numpy.random.SeedSequence(seed).spawn``.

``oat``
    Case 0 is the baseline; then, parameter by parameter, one case per level with every
    other parameter at its baseline (the design of paper 001, figures 3-12). A level equal
    to the baseline is kept, so that each parameter's curve family is complete.
``grid``
    The full factorial of the levels (first parameter slowest).
``lhs`` / ``sobol``
    ``n`` points of a Latin hypercube / scrambled Sobol' sequence
    (``scipy.stats.qmc``) scaled to each parameter's range.
``morris``
    Morris screening trajectories (SALib), ``n`` trajectories on ``levels`` levels.
``sobol_indices``
    Saltelli's sampling for first- and total-order Sobol' indices (SALib), ``n`` base
    samples: ``n (d + 2)`` cases.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from condyle.study.spec import StudySpec

__all__ = ["Design", "make_design", "salib_problem"]


@dataclass(frozen=True, slots=True)
class Design:
    """Cases of a study."""

    names: tuple[str, ...]
    values: np.ndarray  # (n_cases, n_params)
    varied: tuple[str, ...]  # per case: the varied parameter ("" for baseline/others)
    level: np.ndarray  # per case: level index within the varied parameter (-1 if none)
    seeds: np.ndarray  # per case: uint32 seed

    @property
    def n_cases(self) -> int:
        """Number of cases."""
        return int(self.values.shape[0])


def _need_salib():
    try:
        import SALib  # noqa: F401
    except ImportError:
        raise ImportError(
            "the Morris and Sobol'-index designs need SALib: pip install 'condyle[sa]'"
        ) from None


def salib_problem(spec: StudySpec) -> dict:
    """The SALib problem dictionary of a study's parameters."""
    return {
        "num_vars": len(spec.parameters),
        "names": [p.name for p in spec.parameters],
        "bounds": [[p.low, p.high] for p in spec.parameters],
    }


def _oat(spec: StudySpec, base_vals):
    """The baseline, then each parameter through its levels with the others at base."""
    rows, varied, level = [base_vals.copy()], [""], [-1]
    for j, p in enumerate(spec.parameters):
        for i, v in enumerate(p.levels):
            r = base_vals.copy()
            r[j] = v
            rows.append(r)
            varied.append(p.name)
            level.append(i)
    return np.array(rows), varied, level


def _grid(spec: StudySpec, base_vals):
    values = np.array(
        list(itertools.product(*[p.levels for p in spec.parameters])), dtype=float
    ).reshape(-1, len(spec.parameters))
    return values, None, None


def _qmc(spec: StudySpec, base_vals):
    """Latin hypercube or scrambled Sobol' points scaled to the ranges."""
    import warnings

    from scipy.stats import qmc

    d = len(spec.parameters)
    rng = np.random.default_rng(spec.seed)
    if spec.design == "lhs":
        sampler = qmc.LatinHypercube(d=d, seed=rng)
    else:
        sampler = qmc.Sobol(d=d, scramble=True, seed=rng)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Sobol' balance warning for n != 2^m
        u = sampler.random(int(spec.design_options["n"]))
    lo = np.array([p.low for p in spec.parameters])
    hi = np.array([p.high for p in spec.parameters])
    return qmc.scale(u, lo, hi), None, None


def _morris(spec: StudySpec, base_vals):
    _need_salib()
    from SALib.sample import morris

    values = morris.sample(
        salib_problem(spec),
        int(spec.design_options["n"]),
        num_levels=int(spec.design_options["levels"]),
        seed=spec.seed,
    )
    return values, None, None


def _sobol_indices(spec: StudySpec, base_vals):
    _need_salib()
    import warnings

    from SALib.sample import sobol as sobol_sample

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        values = sobol_sample.sample(
            salib_problem(spec),
            int(spec.design_options["n"]),
            calc_second_order=False,
            seed=spec.seed,
        )
    return values, None, None


_MAKERS = {
    "oat": _oat,
    "grid": _grid,
    "lhs": _qmc,
    "sobol": _qmc,
    "morris": _morris,
    "sobol_indices": _sobol_indices,
}


def make_design(spec: StudySpec) -> Design:
    """The cases of ``spec`` (deterministic given the study's seed)."""
    names = tuple(p.name for p in spec.parameters)
    base = spec.base_model.to_flat_dict()
    base_vals = np.array([float(base[n]) for n in names])
    values, varied, level = _MAKERS[spec.design](spec, base_vals)
    n_cases = values.shape[0]
    if varied is None:  # designs that vary every parameter at once
        varied, level = [""] * n_cases, [-1] * n_cases
    seeds = np.array(
        [
            s.generate_state(1)[0]
            for s in np.random.SeedSequence(spec.seed).spawn(n_cases)
        ],
        dtype=np.uint32,
    )
    return Design(
        names=names,
        values=np.asarray(values, dtype=float),
        varied=tuple(varied),
        level=np.asarray(level, dtype=np.int64),
        seeds=seeds,
    )
