"""The interactive reports (``fsa report``, ``fsa compare --html``, ``sitl campaign report --html``)
and the fault marks taken from what happened (``tools.events.fault_marks``).

The pages are opened in the system's headless Chromium through its chromedriver (selenium), from
the file, with the network off (marker ``browser``; skipped, saying why, without them: ``apt-get
install chromium chromium-driver``): no console error, every plot the page's own Bokeh document
holds rendered (counted by its views in the page), a screenshot, and the numbers the page shows
(the metrics table, the sliding band, +-K_s) equal to those of ``fsa analyze``'s metrics.json.
"""
from __future__ import annotations

import json
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tools.cli import main as fsa_main
from tools.events import fault_marks, scenario_fault_marks, text_fault_marks
from tools.flightdata import load_flight_data
from tools.html_report import flat_metrics

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_analysis import KS, synthesise  # noqa: E402
from support import scenario_copy  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
CHROME_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1400,1000")
_KS = ",".join(f"{v:g}" for v in KS)


# --------------------------------------------------------------------------- flights
@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    """A synthesised 512 Hz flight-stack tlog (benchmarks/bench_analysis.py: 12 s, a FAULT text
    half-way) and one without the fault text (its fault then comes from a scenario)."""
    d = tmp_path_factory.mktemp("synth")
    synthesise(d / "flightstack.tlog", 0.2)
    (d / "quiet").mkdir()
    synthesise(d / "quiet" / "flightstack.tlog", 0.2, fault_text=False)
    return d


def _analyze(tlog, out, *extra) -> dict:
    assert fsa_main(["analyze", str(tlog), "--out", str(out), "--ks", _KS, "--quiet", "--no-figures", *extra]) == 0
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def tlog_report(synth, tmp_path_factory):
    """``fsa report`` and ``fsa analyze`` of the synthesised tlog."""
    d = tmp_path_factory.mktemp("tlog_report")
    m = _analyze(synth / "flightstack.tlog", d / "analysis")
    assert fsa_main(["report", str(synth / "flightstack.tlog"), "--out", str(d), "--ks", _KS, "--quiet"]) == 0
    return {"page": d / "report.html", "metrics": m}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """``sitl fly`` (in process) of a 3 s flight_fault55: rotor 3 damaged from t = 0; and its report."""
    from sitl.cli import main as sitl_main
    d = tmp_path_factory.mktemp("run")
    sc = scenario_copy(d, "flight_fault55", 3.0)
    assert sitl_main(["fly", str(sc), "--out", str(d / "run"), "--no-figures"]) == 0
    assert fsa_main(["report", str(d / "run")]) == 0
    return d / "run"


@pytest.fixture(scope="module")
def crash_dir(tmp_path_factory):
    """``sitl fly`` of a 3 s sim_fault50 whose rotor 1 is lost entirely at 1 s: it crashes."""
    from sitl.cli import main as sitl_main
    d = tmp_path_factory.mktemp("crash")
    sc = scenario_copy(d, "sim_fault50", 3.0, faults=[{"rotor": 1, "effectiveness": 0.0, "time_s": 1.0}])
    sitl_main(["fly", str(sc), "--out", str(d / "run"), "--no-figures"])
    assert json.loads((d / "run" / "metrics.json").read_text())["crashed"]
    assert fsa_main(["report", str(d / "run")]) == 0
    return d / "run"


def _page_data(page: Path) -> dict:
    text = page.read_text()
    return json.loads(re.search(r'<script type="application/json" id="fsa-data">(.*?)</script>', text, re.S).group(1))


# --------------------------------------------------------------------------- fault marks
def test_a_rotor_damaged_from_the_start_is_marked_from_the_start_not_at_the_window(synth, tmp_path):
    m = _analyze(synth / "quiet" / "flightstack.tlog", tmp_path / "a", "--scenario", "flight_fault55")
    # flight_fault55: rotor 3 at 45 % from t = 0; its metrics window starts at 1 s
    assert m["fault_time_s"] == 0.0 and m["post_fault_from_s"] == 1.0
    assert m["fault_text"] == "fault: rotor 3 at 45 % effectiveness from the start"
    assert m["events"]["faults"][0]["from_start"] is True
    summary = (tmp_path / "a" / "summary.md").read_text()
    assert "from the start" in summary and "fault time 1.000" not in summary
    assert "RMS error after t_f = 1.000 s (post-fault window, the fault from the start)" in summary


def test_an_injected_fault_is_marked_at_its_own_time(synth, tmp_path):
    m = _analyze(synth / "flightstack.tlog", tmp_path / "b")
    text = next(e for e in m["events"]["statustext"] if e["text"].startswith("FAULT:"))
    assert m["fault_time_s"] == pytest.approx(text["t_s"], abs=1e-6) and m["fault_time_s"] > 5.0
    assert not m["events"]["faults"][0]["from_start"]
    # a text that names a later time: the mark is at that time
    marks = text_fault_marks([{"t_s": 2.0, "text": "FAULT: rotor 2 effectiveness 30 % at t = 4.5 s"}])
    assert marks[0]["t_s"] == 4.5 and marks[0]["text"] == "fault: rotor 2 effectiveness 30 % at 4.500 s"


def test_scenario_fault_marks_in_time_order_with_the_first_tick():
    marks = scenario_fault_marks([{"rotor": 2, "effectiveness": 0.5, "time_s": 5.0},
                                  {"rotor": 3, "effectiveness": 0.45, "time_s": 0.0}], "x", t0_s=0.0)
    assert [k["t_s"] for k in marks] == [0.0, 5.0] and [k["from_start"] for k in marks] == [True, False]
    assert marks[0]["source"] == "scenario x: faults[1]"


def test_png_figures_mark_the_fault_where_it_happened(run_dir, synth):
    """The in-process history of flight_fault55: no dashed line at the window start (1 s) but a note;
    a mid-flight fault: the dashed line at its time."""
    import matplotlib.pyplot as plt
    from tools.figures import _mark_fault
    from tools.tlog_flight import flight_from_tlog
    fd = load_flight_data(run_dir / "history.npz")
    assert fd.meta["post_fault_from_s"] == 1.0 and fault_marks(fd)[0]["from_start"]
    fig, ax = plt.subplots()
    _mark_fault(ax, [fd], ["C0"], top=True)
    assert not ax.lines and [t.get_text() for t in ax.texts] == ["fault: rotor 3 at 45 % effectiveness from the start"]
    plt.close(fig)
    fd2 = flight_from_tlog(synth / "flightstack.tlog", ks=KS)
    fig, ax = plt.subplots()
    _mark_fault(ax, [fd2], ["C0"], top=True)
    assert len(ax.lines) == 1 and ax.lines[0].get_xdata()[0] == pytest.approx(fault_marks(fd2)[0]["t_s"])
    assert not ax.texts
    plt.close(fig)


# --------------------------------------------------------------------------- pages (no browser)
def _assert_self_contained(page: Path) -> None:
    text = page.read_text()
    assert not re.search(r"<script[^>]+src=", text), "a script loaded from elsewhere"
    assert not re.search(r"<link[^>]+href=", text), "a style sheet loaded from elsewhere"
    assert "Bokeh" in text and len(text) > 500_000            # bokeh.js inlined


def test_tlog_report_is_self_contained_and_carries_fsa_analyze_metrics(tlog_report):
    _assert_self_contained(tlog_report["page"])
    assert _page_data(tlog_report["page"])["metrics"] == tlog_report["metrics"]


def test_run_folder_and_crash_reports(run_dir, crash_dir):
    for d in (run_dir, crash_dir):
        _assert_self_contained(d / "report.html")
        ref = json.loads((d / "metrics.json").read_text())
        page = _page_data(d / "report.html")["metrics"]
        assert flat_metrics(page) == flat_metrics(ref)
    assert _page_data(crash_dir / "report.html")["metrics"]["crashed"] is True
    assert "CRASHED" in (crash_dir / "report.html").read_text()


def test_report_of_a_folder_without_a_flight_is_one_line_exit_2(tmp_path, capsys):
    assert fsa_main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "history.npz" in err and "Traceback" not in err


# --------------------------------------------------------------------------- in the browser
@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM and CHROMEDRIVER):
        pytest.skip("chromium and chromedriver not installed (apt-get install chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    for a in CHROME_FLAGS + (f"--user-data-dir={profile}",):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    drv.set_page_load_timeout(600)
    try:
        drv.set_network_conditions(offline=True, latency=0, download_throughput=0, upload_throughput=0)
    except Exception:                      # noqa: BLE001 - older drivers: the page has no network use to stop
        pass
    yield drv
    drv.quit()
    shutil.rmtree(profile, ignore_errors=True)


_VIEWS_JS = """
function walk(v, out) { out.push(v); for (const c of (v.child_views ?? [])) walk(c, out); return out; }
const all = []; for (const v of Object.values(Bokeh.index)) walk(v, all);
const plots = all.filter(v => v.model.type == 'Figure');
const models = [...Bokeh.documents[0].all_models].filter(m => m.type == 'Figure');
return {models: models.length, views: plots.length,
        drawn: plots.filter(v => v.has_finished() && v.frame.bbox.width > 0 && v.frame.bbox.height > 0).length};
"""


def _open(drv, page: Path, shot: Path) -> dict:
    """Load ``page`` from its file; wait (a hang guard, not a timing) for Bokeh's document to be
    idle; return the plot counts, and take a screenshot."""
    from selenium.webdriver.support.ui import WebDriverWait
    drv.get_log("browser")                                  # forget the previous page's messages
    drv.get(page.as_uri())
    WebDriverWait(drv, 600, poll_frequency=0.5).until(
        lambda d: d.execute_script("return typeof Bokeh !== 'undefined' && Bokeh.documents.length > 0 && "
                                   "Bokeh.documents[0].is_idle"))
    counts = drv.execute_script(_VIEWS_JS)
    errors = [e for e in drv.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    height = drv.execute_script("return document.documentElement.scrollHeight")
    drv.set_window_size(1400, min(int(height) + 50, 16000))
    drv.save_screenshot(str(shot))
    from PIL import Image
    with Image.open(shot) as im:
        px = np.asarray(im.convert("L"))
    counts["ink"] = float(np.mean(px < 200))                # fraction of drawn (non-white) pixels
    drv.set_window_size(1400, 1000)
    return counts


def _source(drv, name: str) -> dict:
    return drv.execute_script(f"const d = Bokeh.documents[0].get_model_by_name('{name}').data; "
                              "const e = d instanceof Map ? [...d.entries()] : Object.entries(d); "
                              "return Object.fromEntries(e.map(([k, v]) => [k, Array.from(v)]));")


def _assert_rendered(c: dict, at_least: int) -> None:
    assert c["models"] >= at_least and c["views"] == c["models"] and c["drawn"] == c["models"], c
    assert c["ink"] > 0.02, c


@pytest.mark.browser
def test_tlog_report_in_chromium(browser, tlog_report, tmp_path):
    c = _open(browser, tlog_report["page"], tmp_path / "tlog.png")
    # timeline, 3 attitude, rates, 4 x (sigma, s), 4 nu_eq, 4 rotors, x-y, height, 2 link, 1 esc, timing
    _assert_rendered(c, 1 + 3 + 1 + 8 + 4 + 4 + 2 + 3 + 1)
    m = tlog_report["metrics"]
    table = _source(browser, "metrics_source")
    assert list(zip(table["key"], table["value"])) == flat_metrics(m)
    dt = 1.0 / m["control_rate_hz"]
    for i, ch in enumerate(("p", "q", "r", "T")):
        band = _source(browser, f"band_{ch}")
        assert max(band["y2"]) == pytest.approx(m["sliding_band"][i], rel=1e-12)
        assert max(band["y2"]) == pytest.approx(3.0 * KS[i] * dt, rel=1e-12)
        assert max(_source(browser, f"ks_{ch}")["y"]) == m["ks"][i]
    ev = _source(browser, "events")
    fault = [t for t, k in zip(ev["t"], ev["kind"]) if k == "fault"]
    assert fault == [pytest.approx(m["fault_time_s"], abs=1e-9)]


@pytest.mark.browser
def test_run_folder_and_crash_reports_in_chromium(browser, run_dir, crash_dir, tmp_path):
    for d, n in ((run_dir, 1 + 3 + 1 + 8 + 4 + 4 + 2), (crash_dir, 1 + 3 + 1 + 8 + 4 + 4 + 2)):
        c = _open(browser, d / "report.html", tmp_path / f"{d.parent.name}.png")
        _assert_rendered(c, n)
        ref = json.loads((d / "metrics.json").read_text())
        table = _source(browser, "metrics_source")
        assert list(zip(table["key"], table["value"])) == flat_metrics(ref)
        ev = _source(browser, "events")
        marks = fault_marks(load_flight_data(d / "history.npz"))
        assert [t for t, k in zip(ev["t"], ev["kind"]) if k == "fault"] == [k["t_s"] for k in marks]
        # the simulated flight's true -eps beside nu_eq (3 s at 512 Hz: below MAX_POINTS, every tick drawn)
        h = load_flight_data(d / "history.npz")
        for i, ch in enumerate(("p", "q", "r", "T")):
            eps = _source(browser, f"-eps_indi_{ch}")
            np.testing.assert_array_equal(np.asarray(eps["y"], dtype=float), -h["eps_indi"][:, i])
    assert ref["crashed"] and math.isfinite(ref["simulated_s"])


@pytest.mark.browser
def test_compare_page_in_chromium(browser, synth, tmp_path):
    out = tmp_path / "cmp"
    assert fsa_main(["compare", str(synth / "flightstack.tlog"), str(synth / "quiet" / "flightstack.tlog"),
                     "--labels", "A,B", "--out", str(out), "--ks", _KS, "--quiet", "--html"]) == 0
    ms = json.loads((out / "metrics.json").read_text())
    _assert_self_contained(out / "compare.html")
    c = _open(browser, out / "compare.html", tmp_path / "compare.png")
    _assert_rendered(c, 3 + 1 + 4 + 4 + 4)
    # one shared time axis: every figure's x range is the same model
    assert browser.execute_script("return new Set([...Bokeh.documents[0].all_models].filter(m => m.type == "
                                  "'Figure').map(m => m.x_range.id)).size") == 1
    table = _source(browser, "metrics_source")
    for j, m in enumerate(ms):
        got = dict(zip(table["key"], table[f"f{j}"]))
        for k, v in flat_metrics(m):
            assert got[k] == v


@pytest.mark.slow
@pytest.mark.browser
def test_campaign_page_in_chromium(browser, tmp_path):
    import yaml
    from sitl.campaign.engine import run_campaign
    from sitl.campaign.results import ResultStore
    from sitl.cli import main as sitl_main
    spec = {"campaign": {"scenario": "sim_fault50", "worst_count": 0},
            "overrides": {"scenario": {"scenario": {"duration_s": 1.5},
                                       "faults": [{"rotor": 3, "effectiveness": 0.5, "time_s": 0.5}]}},
            "factors": {"fault_rotor": [1, 3], "fault_mu": [0.0, 0.9]}}
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump(spec, sort_keys=False))
    out = tmp_path / "out"
    run_campaign(f, out, workers=2, figures=False, progress=False, echo=lambda *a, **k: None)
    assert sitl_main(["campaign", "report", str(out), "--no-figures", "--html"]) == 0
    rows, _ = ResultStore(out).read(with_config=False)
    _assert_self_contained(out / "report.html")
    c = _open(browser, out / "report.html", tmp_path / "campaign.png")
    _assert_rendered(c, 1 + 3)
    label = rows[0]["label"]
    from sitl.campaign.report import _slug
    cells = _source(browser, f"cell_{_slug(label)}")
    for mu, rot, surv, runs, cmd in zip(cells["mu"], cells["rotor"], cells["survival"], cells["runs"], cells["rerun"]):
        cell = [r for r in rows if r["factor.fault_mu"] == mu and r["factor.fault_rotor"] == rot]
        assert surv == np.mean([r["status"] == "ok" for r in cell])
        assert all(r["run_id"] in runs for r in cell)
        assert cmd == f"sitl campaign rerun {out} {cell[0]['run_id']}"


# --------------------------------------------------------------------------- streaming reader
def test_records_kept_on_disk_read_back_the_same_and_analyse_the_same(synth):
    """A log read with every type's records spilled to disk (64 kB) gives the same records, the
    same signals and the same metrics as one read into memory."""
    from flightstack.mavlink.tlog import SpilledRecords, read_tlog
    from tools.analysis import analysis_metrics
    from tools.tlog_flight import ANALYSIS_TYPES, flight_from_tlog
    path = synth / "flightstack.tlog"
    mem, disk = read_tlog(path, ANALYSIS_TYPES, spill_bytes=None), read_tlog(path, ANALYSIS_TYPES, spill_bytes=1 << 16)
    assert isinstance(disk.messages["DEBUG_FLOAT_ARRAY"].data, SpilledRecords)
    for name, m in mem.messages.items():
        d = disk.messages[name]
        for f in m.data.dtype.names:
            np.testing.assert_array_equal(d.data[f], m.data[f])
        np.testing.assert_array_equal(d.t_s, m.t_s)
        rows = np.arange(len(m))[::7]
        assert d.data[rows].tobytes() == m.data[rows].tobytes()
        assert d.data[3:50].tobytes() == m.data[3:50].tobytes() and d.data[-1].tobytes() == m.data[-1].tobytes()
    a = flight_from_tlog(path, ks=KS, spill_bytes=None)
    b = flight_from_tlog(path, ks=KS, spill_bytes=1 << 16)
    assert set(a.signals) == set(b.signals)
    for k in a.signals:
        np.testing.assert_array_equal(b[k], a[k])
    assert analysis_metrics(b) == analysis_metrics(a)
