"""The documentation: the site builds with warnings as errors (``mkdocs build --strict``), the API
reference lists the public functions with their parameters, the tutorial notebooks run to the end
(their own asserts included), and the README's Python example runs and shows what it says.

``python tests/test_docs.py`` executes the notebooks in place (their stored outputs are what the
site shows; the site itself does not execute them).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "docs" / "tutorials").glob("*.ipynb"))
EXAMPLE = re.compile(r"<!-- example: s_q -->\s*```python\n(.*?)```\s*<!-- end example -->", re.S)


def execute(path: Path, cwd: Path, write: bool = False) -> None:
    """Run a notebook top to bottom in ``cwd`` (nbclient; a failing cell raises); with ``write``
    store it with its outputs."""
    import nbformat
    from nbclient import NotebookClient
    nb = nbformat.read(path, as_version=4)
    env = dict(os.environ, MPLBACKEND="module://matplotlib_inline.backend_inline")
    os.environ.update(env)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    if write:
        nbformat.write(nb, path)


def test_there_are_four_tutorials():
    assert [p.stem for p in NOTEBOOKS] == ["analyse_tlog", "campaign_envelope", "sec4_fault_case", "tune_ks"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_a_tutorial_runs_to_the_end(path, tmp_path):
    execute(path, tmp_path)


def test_the_site_builds_strict_with_the_api_reference_and_the_tutorials(tmp_path):
    site = tmp_path / "site"
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    api = (site / "api" / "flightlab" / "index.html").read_text()
    for name in ("flightlab.fly", "scenario_overrides", "controller_overrides", "flightlab.read_tlog",
                 "flightlab.campaign", "flightlab.tune", "flightlab.Flight", "ParamError"):
        assert name in api, name
    assert "rad/s^2" in api                                   # units in the parameters
    assert "control_step" in (site / "api" / "kernels" / "index.html").read_text()
    for nb in NOTEBOOKS:                                       # rendered with their stored figures
        html = (site / "tutorials" / nb.stem / "index.html").read_text()
        assert "data:image/png;base64" in html, nb.stem
    for page in ("guide/security", "results/ablation", "results/speed", "architecture", "development"):
        assert (site / page / "index.html").is_file(), page


def test_the_controller_values_page_is_generated_from_the_one_table():
    """docs/guide/controller-values.md is the text ``flightstack.control.tunables_doc`` makes of
    ``CONTROLLER_VALUES`` (regenerate: ``python -m flightstack.control.tunables_doc >
    docs/guide/controller-values.md``), and it lists every value's key and MAVLink names."""
    from flightstack.control.tunables import CONTROLLER_VALUES
    from flightstack.control.tunables_doc import PAGE, page
    text = (ROOT / PAGE).read_text()
    assert text == page(), f"{PAGE} is not the generated text: python -m flightstack.control.tunables_doc > {PAGE}"
    for t in CONTROLLER_VALUES:
        assert f"`{t.key}`" in text
        for name in (t.mavlink.names if t.mavlink else ()):
            assert f"`{name}`" in text


def _example(path: Path) -> str:
    m = EXAMPLE.search(path.read_text())
    assert m, f"{path}: no s_q example"
    return m.group(1)


def test_the_readme_example_flies_changes_a_gain_and_plots_s_q(tmp_path):
    code = _example(ROOT / "README.md")
    assert code == _example(ROOT / "docs" / "getting-started.md")
    assert len(code.strip().splitlines()) < 15
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env=dict(os.environ, MPLBACKEND="Agg"))
    assert res.returncode == 0, res.stderr[-2000:]
    lost_a, lost_b = (float(v) for v in res.stdout.split())
    assert lost_b < lost_a                      # a larger K_s,q keeps s_q on its band longer
    assert (tmp_path / "s_q.png").stat().st_size > 10_000


def test_the_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    for target in re.findall(r"\]\(((?:docs/)[^)#]+)", text):
        assert (ROOT / target).exists(), target
    assert "make study" in text and "make test" in text


if __name__ == "__main__":
    import tempfile
    for nb in (Path(a) for a in sys.argv[1:]) if sys.argv[1:] else NOTEBOOKS:
        with tempfile.TemporaryDirectory() as d:
            print(f"executing {nb.name}", flush=True)
            execute(nb, Path(d), write=True)
