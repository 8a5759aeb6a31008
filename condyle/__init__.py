"""condyle: knee condyle-contact kinematics and parameter studies.

The public API, by pipeline stage (imported lazily: ``import condyle`` loads none of
numba, trimesh or matplotlib until a name is used)::

    condyle.fit_ellipse, condyle.fit_ellipses          # condyle.fitting
    condyle.extract_knee, condyle.load_knee_geometry   # condyle.anatomy
    condyle.KneeModel, condyle.load_model, condyle.save_model,
    condyle.model_from_geometry, condyle.LoadTable,
    condyle.read_load_table                             # condyle.model
    condyle.solve, condyle.solve_batch, condyle.laxity_envelope,
    condyle.solve_squat                                 # condyle.solver
    condyle.load_study, condyle.run_study, condyle.load_results   # condyle.study
    condyle.calibrate, condyle.propagate_fit_uncertainty          # condyle.calibration
    condyle.run_paper_study                            # condyle.paper
    condyle.Ellipse                                    # condyle.geometry
    condyle.ConfigError                                # every input file's error type
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_API = {
    "Ellipse": "condyle.geometry",
    "fit_ellipse": "condyle.fitting",
    "fit_ellipses": "condyle.fitting",
    "extract_knee": "condyle.anatomy",
    "load_knee_geometry": "condyle.anatomy",
    "KneeModel": "condyle.model",
    "load_model": "condyle.model",
    "save_model": "condyle.model",
    "model_from_geometry": "condyle.model",
    "LoadTable": "condyle.model",
    "read_load_table": "condyle.model",
    "solve": "condyle.solver",
    "solve_batch": "condyle.solver",
    "laxity_envelope": "condyle.solver",
    "solve_squat": "condyle.solver",
    "load_study": "condyle.study",
    "run_study": "condyle.study",
    "load_results": "condyle.study",
    "calibrate": "condyle.calibration",
    "propagate_fit_uncertainty": "condyle.calibration",
    "run_paper_study": "condyle.paper",
    "ConfigError": "condyle.config",
}

__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str):
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module 'condyle' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
