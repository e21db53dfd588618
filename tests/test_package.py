"""The project installs like a library: a wheel carries every shipped parameter file
(``flightstack/_params``, by ``setup.py``) and, installed without the checkout, finds them by name.

The wheel is built without build isolation (the test environment's setuptools, no download) and
unpacked into a folder that stands for ``site-packages``; a fresh interpreter started elsewhere
imports the packages from there and loads every named scenario, controller, study and campaign.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
                    "--wheel-dir", str(d), str(ROOT)], check=True, capture_output=True, text=True)
    (whl,) = d.glob("flightstack-*.whl")
    return whl


def test_the_wheel_carries_every_parameter_file_and_the_api(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = sorted(p.relative_to(ROOT / "params").as_posix() for p in (ROOT / "params").rglob("*.yaml"))
    assert shipped and all(f"flightstack/_params/{n}" in names for n in shipped)
    assert {"flightlab/__init__.py", "flightlab/kernels.py", "sitl/api.py", "tools/flight.py"} <= names


def test_installed_without_the_checkout_the_names_are_found(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = """
import sys
import flightstack, flightlab
from flightstack.schema import params_dir
from sitl.campaign.schema import load_campaign
from sitl.config import load_scenario
assert flightstack.__file__.startswith(sys.argv[1]), flightstack.__file__
kinds = {k: sorted(p.stem for p in (params_dir() / k).glob("*.yaml")) for k in ("scenarios", "controllers", "campaigns")}
for n in kinds["scenarios"]:
    sc = load_scenario(n)
    assert str(sc.path).startswith(sys.argv[1]), sc.path
for n in kinds["controllers"]:
    flightlab.load_controller(n)
for n in kinds["campaigns"]:
    load_campaign(n)
print(params_dir(), len(kinds["scenarios"]), len(kinds["controllers"]), len(kinds["campaigns"]))
"""
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "NUMBA_CACHE_DIR": str(tmp_path / "nb")}
    res = subprocess.run([sys.executable, "-c", code, str(site)], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    where, n_sc, n_ctrl, n_camp = res.stdout.split()
    assert where == str(site / "flightstack" / "_params")
    assert int(n_sc) == len(list((ROOT / "params" / "scenarios").glob("*.yaml"))) >= 7
    assert int(n_ctrl) >= 5 and int(n_camp) >= 5


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parent.parent / "benchmarks").glob("bench_*.py")),
                         ids=lambda p: p.name)
def test_every_benchmark_imports(path):
    """Each benchmark the README names loads (its imports name what the code defines: a moved
    name breaks a benchmark no test flies) and runs only under ``__main__``."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"bench_check_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert callable(getattr(module, "main", None)), f"{path.name}: no main()"
