"""Sphinx configuration of condyle's documentation.

Sphinx, not MkDocs: the API reference comes from the numpydoc docstrings (autodoc,
autosummary and numpydoc, as scikit-image, SciPy and SALib build theirs), and the
tutorials are Python scripts that sphinx-gallery runs at every build, so a tutorial
that stops working fails the build. ``make -C docs html`` (or the README's command)
builds it with warnings as errors.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import condyle  # noqa: E402

project = "condyle"
author = "condyle developers"
copyright = "2026, condyle developers"
release = version = condyle.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "tutorials/README.rst", "**.ipynb_checkpoints"]
templates_path = []
html_theme = "furo"
html_title = f"condyle {release}"
html_static_path = []
nitpicky = False

autosummary_generate = True
autodoc_typehints = "none"  # numpydoc's parameter lists carry the types
autodoc_default_options = {"members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
myst_heading_anchors = 3

# the tutorials use the compiled kernels (compiled in this process where the cache does
# not hold them yet), so their timings are a compiled run's and no background compile
# outlives the build
os.environ.setdefault("CONDYLE_KERNELS", "compiled")

sphinx_gallery_conf = {
    "examples_dirs": ["tutorials"],
    "gallery_dirs": ["auto_tutorials"],
    "filename_pattern": r"/tut_",
    "ignore_pattern": r"__init__\.py",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "capture_repr": ("_repr_html_", "__repr__"),
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "min_reported_time": 1,
    "within_subsection_order": "FileNameSortKey",
}

# --------------------------------------------------------------------------- the API
# One page per package: the names of its ``__all__`` (functions and classes; an object
# another package already lists is listed once), each on its own generated page.
API = [
    ("condyle.fitting", "Ellipse fits"),
    ("condyle.geometry", "Geometry"),
    ("condyle.anatomy", "Bones: meshes, point clouds, frames, profiles, horns"),
    ("condyle.model", "Knee models"),
    ("condyle.solver", "The knee solver"),
    ("condyle.study", "Parameter studies"),
    ("condyle.calibration", "Calibration and uncertainty"),
    ("condyle.io.opensim", "OpenSim export"),
    ("condyle.io.osim_host", "OpenSim host models"),
    ("condyle.limb", "Planar limb dynamics"),
    ("condyle.paper", "The paper's study"),
    ("condyle.plots", "Figures"),
    ("condyle.plots.knee3d", "Pictures of a solved knee"),
    ("condyle.examples", "Shipped examples"),
    ("condyle.config", "Input files"),
]


def _write_api() -> None:
    out = HERE / "api"
    out.mkdir(exist_ok=True)
    seen: set[int] = set()
    index = [
        "API reference",
        "=============",
        "",
        "The top-level names (``condyle.solve``, ``condyle.fit_ellipse``, ...) are the",
        "same objects as below, imported lazily.",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ]
    for mod, title in API:
        m = importlib.import_module(mod)
        names = []
        for n in getattr(m, "__all__", []):
            obj = getattr(m, n)
            if not (callable(obj) or isinstance(obj, type)) or id(obj) in seen:
                continue
            seen.add(id(obj))
            names.append(n)
        head = f"``{mod}``: {title}"
        lines = [
            head,
            "=" * len(head),
            "",
            f".. automodule:: {mod}",
            "   :no-members:",
            "",
            f".. currentmodule:: {mod}",
            "",
            ".. autosummary::",
            "   :toctree: generated",
            "   :nosignatures:",
            "",
            *[f"   {n}" for n in names],
            "",
        ]
        text = "\n".join(lines)
        page = out / f"{mod}.rst"
        if not page.is_file() or page.read_text() != text:
            page.write_text(text)
        index.append(f"   {mod}")
    text = "\n".join(index) + "\n"
    page = out / "index.rst"
    if not page.is_file() or page.read_text() != text:
        page.write_text(text)


_write_api()


# ------------------------------------------------------------------- the command line
def _write_cli() -> None:
    """``cli.rst``: every command's ``--help``, as argparse prints it (80 columns)."""
    import argparse

    from condyle.cli import build_parser

    os.environ["COLUMNS"] = "88"
    lines = [
        "The command line",
        "================",
        "",
        "Every command's help, as ``condyle COMMAND --help`` prints it. Shipped studies",
        "and models are usable by name (``condyle run paper``, ``condyle solve knee_a``);",
        "``condyle examples`` lists them.",
        "",
    ]

    def walk(parser: argparse.ArgumentParser, path: list[str]) -> None:
        title = "``" + " ".join(["condyle", *path]) + "``"
        if path:
            lines.extend([title, ("-" if len(path) == 1 else "~") * len(title), ""])
        lines.append(".. code-block:: text")
        lines.append("")
        lines.extend("   " + ln if ln else "" for ln in parser.format_help().splitlines())
        lines.append("")
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, [*path, name])

    walk(build_parser(), [])
    text = "\n".join(lines) + "\n"
    page = HERE / "cli.rst"
    if not page.is_file() or page.read_text() != text:
        page.write_text(text)


_write_cli()
