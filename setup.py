"""Build hook: the shipped data (meshes with their provenance and licence notices,
studies and models, reference data) go into the wheel under ``condyle/_shipped/``, so an
installed condyle finds them with ``importlib.resources`` (``condyle._paths``). The
repository keeps them at its top level (``meshes/``, ``studies/``); an editable install
reads them there."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

SHIPPED = ("meshes", "studies")


class BuildPyWithData(build_py):
    def run(self):
        super().run()
        root = Path(__file__).resolve().parent
        dest = Path(self.build_lib) / "condyle" / "_shipped"
        for name in SHIPPED:
            src = root / name
            if src.is_dir():
                shutil.copytree(
                    src,
                    dest / name,
                    dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
                )


setup(cmdclass={"build_py": BuildPyWithData})
