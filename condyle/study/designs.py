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


def make_design(spec: StudySpec) -> Design:
    """The cases of ``spec`` (deterministic given the study's seed)."""
    names = tuple(p.name for p in spec.parameters)
    base = spec.base_model.to_flat_dict()
    base_vals = np.array([float(base[n]) for n in names])
    d = len(names)
    varied: list[str] = []
    level: list[int] = []
    if spec.design == "oat":
        rows = [base_vals.copy()]
        varied.append("")
        level.append(-1)
        for j, p in enumerate(spec.parameters):
            for i, v in enumerate(p.levels):
                r = base_vals.copy()
                r[j] = v
                rows.append(r)
                varied.append(p.name)
                level.append(i)
        values = np.array(rows)
    elif spec.design == "grid":
        values = np.array(
            list(itertools.product(*[p.levels for p in spec.parameters])), dtype=float
        ).reshape(-1, d)
        varied = [""] * len(values)
        level = [-1] * len(values)
    elif spec.design in ("lhs", "sobol"):
        from scipy.stats import qmc

        n = int(spec.design_options["n"])
        if spec.design == "lhs":
            sampler = qmc.LatinHypercube(d=d, seed=np.random.default_rng(spec.seed))
        else:
            sampler = qmc.Sobol(d=d, scramble=True, seed=np.random.default_rng(spec.seed))
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Sobol' balance warning for n != 2^m
            u = sampler.random(n)
        lo = np.array([p.low for p in spec.parameters])
        hi = np.array([p.high for p in spec.parameters])
        values = qmc.scale(u, lo, hi)
        varied = [""] * n
        level = [-1] * n
    elif spec.design == "morris":
        _need_salib()
        from SALib.sample import morris

        values = morris.sample(
            salib_problem(spec),
            int(spec.design_options["n"]),
            num_levels=int(spec.design_options["levels"]),
            seed=spec.seed,
        )
        varied = [""] * len(values)
        level = [-1] * len(values)
    elif spec.design == "sobol_indices":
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
        varied = [""] * len(values)
        level = [-1] * len(values)
    else:  # pragma: no cover - validated in spec
        raise ValueError(spec.design)
    n_cases = values.shape[0]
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
