"""The shipped parameter files as package data.

``params/`` stays at the top of the repository (every command, test and page names its files
there); a built wheel carries a copy at ``flightstack/_params``, where
:func:`flightstack.schema.params_dir` finds it when the package is installed without the checkout.
Everything else about the build is in ``pyproject.toml``.
"""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildWithParams(build_py):
    """``build_py`` that also copies ``params/**/*.yaml`` into ``flightstack/_params``."""

    def run(self):
        super().run()
        src = Path(__file__).resolve().parent / "params"
        dest = Path(self.build_lib) / "flightstack" / "_params"
        if dest.exists():
            shutil.rmtree(dest)
        for f in sorted(src.rglob("*.yaml")):
            target = dest / f.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(f, target)


setup(cmdclass={"build_py": BuildWithParams})
