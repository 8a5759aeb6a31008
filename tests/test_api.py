"""The public API at the top level, imported lazily."""

import subprocess
import sys

import pytest

import condyle


def _loaded_after(code: str) -> set[str]:
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            code + "\nimport sys; print(' '.join(sorted(sys.modules)))",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return {m.split(".")[0] for m in out}


def test_import_and_help_load_no_heavy_library():
    heavy = {"numba", "trimesh", "matplotlib", "pandas", "scipy"}
    assert not heavy & _loaded_after("import condyle")
    assert not heavy & _loaded_after(
        "from condyle.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    )


@pytest.mark.parametrize(
    ("name", "module"),
    [
        ("fit_ellipse", "condyle.fitting"),
        ("fit_ellipses", "condyle.fitting"),
        ("extract_knee", "condyle.anatomy"),
        ("load_model", "condyle.model"),
        ("KneeModel", "condyle.model"),
        ("solve", "condyle.solver"),
        ("solve_batch", "condyle.solver"),
        ("run_study", "condyle.study"),
        ("load_study", "condyle.study"),
        ("calibrate", "condyle.calibration"),
        ("run_paper_study", "condyle.paper"),
        ("Ellipse", "condyle.geometry"),
        ("ConfigError", "condyle.config"),
    ],
)
def test_public_names_are_the_stage_functions(name, module):
    import importlib

    assert getattr(condyle, name) is getattr(importlib.import_module(module), name)
    assert name in condyle.__all__ and name in dir(condyle)


def test_unknown_attribute():
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        condyle.nope  # noqa: B018
