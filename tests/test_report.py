"""The run report (zerog.report.html): deterministic, verifiable, escaped, and checked in a real browser.

One paper run (and one short rig run) per session, shared by every test here. The browser tests open the
reports in Debian's headless Chromium through chromedriver (selenium); where /usr/bin/chromium or
/usr/bin/chromedriver is absent they are skipped with that reason (``make test`` installs them where it can).
Screenshots are kept in each test's tmp folder.

Reference values: the verdicts and figures the page shows are compared with summary.json, the file the run
wrote (zerog.job.summary), never with the report code's own tables; "changed" is judged by SHA-256 computed
here with hashlib.
"""

from __future__ import annotations

import hashlib
import html.parser
import json
import re
import shutil
import tempfile
import tomllib
from pathlib import Path

import pytest

from zerog import job
from zerog.errors import ReportError
from zerog.report import html as report_html
from zerog.report.outdir import MANIFEST
from zerog.scenario import builtin_path, loads_text

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

HOSTILE_NAME = "<script>window.zerogPwned=1<img src=x onerror=window.zerogPwned=2>"
HOSTILE_DESCRIPTION = ('</script><script>window.zerogPwned=3</script><!--<img src=x onerror="window.zerogPwned=4"> '
                       '& "quotes" \u2028')


def _scenario_text(builtin: str, **changes) -> str:
    """A built-in scenario's text with some top-level or [trajectory] keys changed (TOML written by hand)."""
    text = builtin_path(builtin).read_text(encoding="utf-8")
    for key, value in changes.items():
        line = f"{key} = {json.dumps(value)}"
        text, count = re.subn(rf"(?m)^{key} = .*$", lambda m: line, text, count=1)
        assert count == 1, key
    return text


def _run(folder: Path, text: str, *, report: bool = True) -> Path:
    sc = loads_text(text, file=f"<{folder.name}>")
    jr = job.compute(sc)
    job.write(jr, folder, report=report)
    return folder


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory) -> Path:
    """The built-in paper scenario, run once, its report written with it (zerog run --report)."""
    folder = tmp_path_factory.mktemp("report-paper") / "paper"
    return _run(folder, builtin_path("paper").read_text(encoding="utf-8"))


@pytest.fixture(scope="session")
def hostile_run(tmp_path_factory) -> Path:
    """A short paper run whose name and description hold script tags and an onerror attribute."""
    folder = tmp_path_factory.mktemp("report-hostile") / "hostile"
    text = _scenario_text("paper", name=HOSTILE_NAME, description=HOSTILE_DESCRIPTION, duration=2.0, samples=101)
    text += ('\n[pedigree]\n"field.unloading_error" = "published: seed paper, Results"\n'
             f'"arm.parameters.l2" = {json.dumps("assumed: " + HOSTILE_DESCRIPTION)}\n')
    return _run(folder, text)


@pytest.fixture(scope="session")
def rig_run(tmp_path_factory) -> Path:
    """The built-in paper-rig scenario shortened to 2 s (201 samples): boom, carriages, cables, budget."""
    folder = tmp_path_factory.mktemp("report-rig") / "rig"
    return _run(folder, _scenario_text("paper-rig", duration=2.0, samples=201))


# ---------------------------------------------------------------------------
# without a browser
# ---------------------------------------------------------------------------

def test_report_is_deterministic_and_part_of_the_run(paper_run, tmp_path):
    """Two reports of one folder are byte-identical (and equal the one written with the run); the run's manifest
    lists report.html with its SHA-256; the report's own manifest lists every other file with its SHA-256."""
    first = report_html.build(paper_run)
    second = report_html.build(paper_run)
    assert first == second
    assert first == (paper_run / "report.html").read_bytes()
    manifest = json.loads((paper_run / MANIFEST).read_text())["files"]
    assert manifest["report.html"]["sha256"] == hashlib.sha256(first).hexdigest()
    stated = report_html.embedded_manifest(first)["files"]
    assert set(stated) == set(manifest) - {"report.html"}
    for name, entry in stated.items():
        assert entry["sha256"] == hashlib.sha256((paper_run / name).read_bytes()).hexdigest(), name
    out = report_html.write_report(paper_run, tmp_path / "again.html")
    assert out.read_bytes() == first


def test_verify_detects_one_changed_byte_in_every_file(paper_run, tmp_path):
    """--verify: the untouched folder matches; one byte changed in any file it states, a file removed, or a file of
    zerog's that it does not state, each makes it not match and names the file."""
    report = paper_run / "report.html"
    assert report_html.verify(report, paper_run).matches
    stated = sorted(report_html.embedded_manifest(report.read_bytes())["files"])
    assert {"summary.json", "timeseries.csv"} <= set(stated)
    for name in stated:
        copy = tmp_path / f"copy-{name}"
        shutil.copytree(paper_run, copy)
        data = bytearray((copy / name).read_bytes())
        data[len(data) // 2] ^= 0x01
        (copy / name).write_bytes(bytes(data))
        v = report_html.verify(report, copy)
        assert not v.matches and any(p.startswith(f"{name}:") for p in v.problems), (name, v.problems)
    gone = tmp_path / "gone"
    shutil.copytree(paper_run, gone)
    (gone / "summary.json").unlink()
    assert not report_html.verify(report, gone).matches


def test_verify_on_the_command_line(paper_run, tmp_path):
    """`zerog report --verify` exits 0 on a match and 1 on a mismatch; `zerog report` refuses a changed folder (2)."""
    from typer.testing import CliRunner

    from zerog.cli import app

    runner = CliRunner()
    ok = runner.invoke(app, ["report", "--verify", str(paper_run / "report.html"), str(paper_run)])
    assert ok.exit_code == 0, ok.output
    copy = tmp_path / "changed"
    shutil.copytree(paper_run, copy)
    with open(copy / "timeseries.csv", "ab") as fh:
        fh.write(b"\n")
    bad = runner.invoke(app, ["report", "--verify", str(paper_run / "report.html"), str(copy)])
    assert bad.exit_code == 1
    refused = runner.invoke(app, ["report", str(copy), "--out", str(tmp_path / "r.html")])
    assert refused.exit_code == 2 and not (tmp_path / "r.html").exists()
    with pytest.raises(ReportError, match="changed since zerog wrote it"):
        report_html.build(copy)


class _Scripts(html.parser.HTMLParser):
    """Every element and attribute of a page, as an HTML parser sees them."""

    def __init__(self):
        super().__init__()
        self.scripts, self.handlers, self.title = [], [], ""
        self._in_title = False

    def handle_starttag(self, tag, attrs):
        if tag == "script":
            self.scripts.append(dict(attrs))
        self.handlers += [k for k, _ in attrs if k.startswith("on")]
        self._in_title = tag == "title"

    def handle_data(self, data):
        if self._in_title:
            self.title += data

    def handle_endtag(self, tag):
        self._in_title = False


def test_scenario_text_is_escaped(hostile_run):
    """A name and description with script tags and onerror: the parsed page holds only zerog's four scripts and no
    event-handler attribute, and the title shows the name as text."""
    page = (hostile_run / "report.html").read_text(encoding="utf-8")
    p = _Scripts()
    p.feed(page)
    assert [s.get("type") for s in p.scripts] == ["application/json", "application/json", None, None]
    assert p.handlers == []
    assert HOSTILE_NAME in p.title
    assert "window.zerogPwned" in page  # the text is there, as text


def test_pedigree_is_the_scenarios(hostile_run):
    """The scenario's [pedigree] table appears beside its keys (escaped); a key it does not name says so."""
    page = (hostile_run / "report.html").read_text(encoding="utf-8")
    rows = dict(re.findall(r'<tr><td><code>([a-z_.0-9]+)</code></td><td class="mono">[^<]*</td><td>([^<]*)</td></tr>',
                           page))
    assert rows["field.unloading_error"] == "published: seed paper, Results"
    assert html_unescape(rows["arm.parameters.l2"]) == "assumed: " + HOSTILE_DESCRIPTION
    assert rows["arm.parameters.l1"] == "not stated by the scenario"


def test_shown_verdicts_equal_summary(paper_run):
    """Every check of summary.json appears with its own verdict, and the page's evidence rows per joint equal
    summary.json's per-joint figures against the tolerance."""
    summary = json.loads((paper_run / "summary.json").read_text())
    page = (paper_run / "report.html").read_text(encoding="utf-8")
    shown = dict(re.findall(r'<tr data-check="([a-z_]+)" data-passed="(true|false)"><td><code>', page))
    want = {c["name"]: ("true" if c["passed"] else "false") for c in summary["checks"]["items"]}
    assert shown == want and len(want) == 3
    rows = re.findall(r'<tr data-check="inverse_vs_mujoco" data-item="[^"]*" data-passed="(true|false)">', page)
    tol = next(c["tolerance"] for c in summary["checks"]["items"] if c["name"] == "inverse_vs_mujoco")
    assert rows == ["true" if v <= tol else "false" for v in summary["crosscheck"]["max_rel_error"]]


def test_provenance_is_the_runs(paper_run):
    """The scenario text shown hashes to the SHA-256 shown (computed here), and the versions shown are the ones the
    run recorded in summary.json."""
    summary = json.loads((paper_run / "summary.json").read_text())
    prov = summary["provenance"]
    text = builtin_path("paper").read_text(encoding="utf-8")
    assert prov["scenario"]["text"] == text
    assert prov["scenario"]["sha256"] == hashlib.sha256(text.encode()).hexdigest()
    page = (paper_run / "report.html").read_text(encoding="utf-8")
    assert f'<code id="scenario-sha256">{prov["scenario"]["sha256"]}</code>' in page
    assert tomllib.loads(html_unescape(re.search(r'<pre id="scenario-text">(.*?)</pre>', page, re.S).group(1))) == \
        tomllib.loads(text)
    for dist, version in prov["versions"].items():
        assert f"<th>{dist}</th><td class=\"mono\">{version}</td>" in page


def html_unescape(s: str) -> str:
    import html as h

    return h.unescape(s)


def test_report_size_and_content(rig_run):
    """A rig run's report holds the budget waterfall, the cable and servo figures and the rig in its 3-D scene."""
    page = (rig_run / "report.html").read_bytes()
    assert len(page) < 10e6
    data = json.loads(re.search(rb'<script type="application/json" id="zerog-data">(.*?)</script>', page, re.S)
                      .group(1).decode())
    kinds = [d["type"] for f in data["figures"] for d in f["figure"]["data"]]
    assert "waterfall" in kinds
    scene = data["scene"]
    summary = json.loads((rig_run / "summary.json").read_text())
    assert scene["rig"]["links"] == summary["rig"]["suspended_links"]
    assert len(scene["rig"]["carriages"]) == len(scene["t"]) == len(scene["origins"])


@pytest.fixture(scope="session")
def study_like_folder(tmp_path_factory) -> Path:
    """A folder as `zerog study` and `zerog analyse` leave it (no manifest): summary.json, a CSV and a PNG, with
    script tags and an onerror attribute in a name, a message and a column header."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = tmp_path_factory.mktemp("report-study") / "study"
    folder.mkdir()
    summary = {"study": {"name": HOSTILE_NAME}, "requirement": {"delta_max": 7e-6, "how": "interpolation"},
               "failed": [{"id": 3, "message": HOSTILE_DESCRIPTION}]}
    (folder / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    (folder / "results.csv").write_text(f'id,"{HOSTILE_NAME}"\n1,0.5\n2,0.25\n', encoding="utf-8")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    fig.savefig(folder / "admissible_map.png")
    plt.close(fig)
    return folder


def test_study_folder_report(study_like_folder, tmp_path):
    """A folder without a manifest: deterministic, its texts escaped (two scripts of zerog's, no handler), its
    table in full, and --verify catches one changed byte in each file."""
    first = report_html.build(study_like_folder)
    assert first == report_html.build(study_like_folder)
    page = first.decode("utf-8")
    p = _Scripts()
    p.feed(page)
    assert [s.get("type") for s in p.scripts] == ["application/json", None] and p.handlers == []
    assert page.count("<td>0.25</td>") == 1
    out = tmp_path / "study.html"
    out.write_bytes(first)
    assert report_html.verify(out, study_like_folder).matches
    for name in ("summary.json", "results.csv", "admissible_map.png"):
        copy = tmp_path / f"copy-{name}"
        shutil.copytree(study_like_folder, copy)
        data = bytearray((copy / name).read_bytes())
        data[-1] ^= 0x01
        (copy / name).write_bytes(bytes(data))
        assert not report_html.verify(out, copy).matches, name


# ---------------------------------------------------------------------------
# in a browser
# ---------------------------------------------------------------------------

_LISTEN = """
window.__zerogCsp = [];
document.addEventListener('securitypolicyviolation', function (e) {
  window.__zerogCsp.push(e.violatedDirective + ' ' + e.blockedURI);
});
"""


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        pytest.skip(f"the browser tests need Debian's chromium and chromium-driver ({CHROMIUM}, {CHROMEDRIVER}); "
                    "they are absent here (`make test` installs them as root with apt-get)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    profile = tempfile.mkdtemp(prefix="zerog-chromium-", dir=tmp_path_factory.mktemp("chromium"))
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-extensions", "--disable-default-apps", "--host-resolver-rules=MAP * ~NOTFOUND",
                "--window-size=1280,1000", f"--user-data-dir={profile}"):
        opts.add_argument(arg)
    opts.binary_location = str(CHROMIUM)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": _LISTEN})
    yield driver
    driver.quit()


def _open(driver, page: Path):
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get_log("browser")
    driver.get_log("performance")
    driver.get(page.resolve().as_uri())
    n = len(json.loads(re.search(r'<script type="application/json" id="zerog-data">(.*?)</script>',
                                 page.read_text(encoding="utf-8"), re.S).group(1))["figures"])
    WebDriverWait(driver, 600).until(lambda d: d.execute_script(
        "return window.zerogReport && (window.zerogReport.figuresDrawn + window.zerogReport.figuresFailed.length)")
        == n)
    return n


def _requests(driver) -> list[str]:
    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg.get("method") == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    return urls


def _check_page(driver, page: Path, shots: Path) -> dict:
    """The checks every report must pass in the browser; returns what the page reports of itself."""
    n = _open(driver, page)
    state = driver.execute_script("return window.zerogReport")
    assert state["figuresFailed"] == [] and state["figuresDrawn"] == n and n > 0
    # every figure: a plotly SVG of non-zero size with drawn curves
    sizes = driver.execute_script("""
      return Array.from(document.querySelectorAll('div.plot')).map(function (el) {
        var svg = el.querySelector('svg.main-svg'); var r = svg ? svg.getBoundingClientRect() : {width: 0, height: 0};
        var drawn = Array.from(el.querySelectorAll('g.trace path')).filter(function (p) {
          var d = p.getAttribute('d'); return d && d.length > 2 && d !== 'M0,0Z'; });
        return [el.id, r.width, r.height, drawn.length];
      });""")
    assert len(sizes) == n
    for fid, w, h, curves in sizes:
        assert w > 100 and h > 100 and curves > 0, (fid, w, h, curves)
    errors = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == []
    assert driver.execute_script("return window.__zerogCsp") == []
    assert driver.execute_script("return window.zerogPwned === undefined")
    resources = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    assert resources == []
    own = page.resolve().as_uri()
    # the page's requests: none but itself (chrome:// and devtools:// are the browser's own pages, not the report's)
    assert [u for u in _requests(driver)
            if u != own and not u.startswith(("data:", "blob:", "about:", "chrome:", "chrome-untrusted:", "devtools:"))] == []
    driver.save_screenshot(str(shots / f"{page.parent.name}-top.png"))
    return state


def _scene_shots(driver, shots: Path, tag: str) -> tuple[bytes, bytes]:
    canvas = driver.find_element("id", "scene")
    driver.execute_script("arguments[0].scrollIntoView()", canvas)
    first = canvas.screenshot_as_png
    (shots / f"{tag}-scene-start.png").write_bytes(first)
    driver.execute_script("var s = document.getElementById('slider'); s.value = s.max;"
                          "s.dispatchEvent(new Event('input'));")
    assert driver.execute_script("return window.zerogReport.sceneFrame") == \
        int(driver.execute_script("return document.getElementById('slider').max"))
    last = canvas.screenshot_as_png
    (shots / f"{tag}-scene-end.png").write_bytes(last)
    return first, last


def _verdicts_shown(driver) -> dict:
    return driver.execute_script("""
      var out = {};
      document.querySelectorAll('#verdicts tr[data-check]').forEach(function (tr) {
        out[tr.dataset.check] = tr.querySelector('td.verdict').textContent.trim();
      });
      return out;""")


def _blank(png: bytes) -> bool:
    """Whether a screenshot is one colour (nothing drawn), decoded with matplotlib's PNG reader."""
    import io

    import matplotlib.image as mpimg
    import numpy as np

    img = mpimg.imread(io.BytesIO(png), format="png")
    return bool(np.all(img == img[0, 0]))


def test_paper_report_in_chromium(browser, paper_run, tmp_path):
    """The paper run's report: no console error, no request, no CSP violation, every figure drawn, the 3-D view
    drawn and moved by the slider (two screenshots differ), the verdicts shown equal summary.json's."""
    _check_page(browser, paper_run / "report.html", tmp_path)
    first, last = _scene_shots(browser, tmp_path, "paper")
    assert not _blank(first) and first != last
    summary = json.loads((paper_run / "summary.json").read_text())
    assert _verdicts_shown(browser) == {c["name"]: "PASS" if c["passed"] else "FAIL" for c in summary["checks"]["items"]}
    overall = browser.execute_script("return document.getElementById('overall').dataset.passed")
    assert overall == ("true" if summary["checks"]["passed"] else "false")


def test_rig_report_in_chromium(browser, rig_run, tmp_path):
    """The rig run's report: the same checks; the cable-angle factor changes the scene too."""
    _check_page(browser, rig_run / "report.html", tmp_path)
    first, last = _scene_shots(browser, tmp_path, "rig")
    assert not _blank(first) and first != last
    browser.execute_script("var e = document.getElementById('exaggerate'); e.value = '200';"
                           "e.dispatchEvent(new Event('input'));")
    exaggerated = browser.find_element("id", "scene").screenshot_as_png
    (tmp_path / "rig-scene-exaggerated.png").write_bytes(exaggerated)
    assert exaggerated != last
    summary = json.loads((rig_run / "summary.json").read_text())
    assert _verdicts_shown(browser) == {c["name"]: "PASS" if c["passed"] else "FAIL" for c in summary["checks"]["items"]}


def test_hostile_names_do_not_run_in_chromium(browser, hostile_run, tmp_path):
    """The scenario's script tags and onerror attribute do not run: window.zerogPwned stays undefined, no CSP
    violation (nothing of theirs even tried), and the title and description show their text."""
    _check_page(browser, hostile_run / "report.html", tmp_path)
    assert browser.find_element("id", "title").text == HOSTILE_NAME
    assert browser.find_element("id", "description").text.startswith("</script><script>window.zerogPwned=3")


def test_study_folder_report_in_chromium(browser, study_like_folder, tmp_path):
    """The study-like folder's report in the browser: its figure drawn, nothing of the folder's text runs."""
    page = tmp_path / "study.html"
    page.write_bytes(report_html.build(study_like_folder))
    browser.get_log("browser")
    browser.get(page.resolve().as_uri())
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(browser, 600).until(lambda d: d.execute_script(
        "return window.zerogReport && window.zerogReport.figuresDrawn + window.zerogReport.figuresFailed.length") == 1)
    assert browser.execute_script("return window.zerogReport.figuresFailed") == []
    assert browser.execute_script("return window.zerogPwned === undefined")
    assert browser.execute_script("return window.__zerogCsp") == []
    assert [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")] == []
    assert browser.find_element("id", "title").text == HOSTILE_NAME
    browser.save_screenshot(str(tmp_path / "study-top.png"))


# ---------------------------------------------------------------------------
# a real study and a real analysis (zerog study --report, zerog analyse --report)
# ---------------------------------------------------------------------------

STUDY_TOML = '''
name = "report-grid"
description = "largest |delta| keeping every joint's peak error within 2.5 times its orbit peak"
base = "paper-rig"
objectives = ["peak_error_Nm", "peak_error_fraction"]
requirements = ["peak_error_fraction <= 2.5"]
[set]
"trajectory.duration" = 0.6
"trajectory.samples" = 31
[plan]
type = "grid"
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
range = { from = -0.005, to = 0.0, n = 3 }
[[parameter]]
key = "rig.linear.bandwidth_hz"
values = [3.0, -1.0]
'''


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory) -> Path:
    """`zerog study S --report` on a 6-row grid of the built-in paper-rig (0.6 s): delta × bandwidth, a requirement
    that holds near delta = 0 only, and a bandwidth of -1 Hz that makes 3 rows fail with their message."""
    from typer.testing import CliRunner

    from zerog.cli import app

    root = tmp_path_factory.mktemp("report-study-real")
    (root / "s.toml").write_text(STUDY_TOML, encoding="utf-8")
    r = CliRunner().invoke(app, ["study", str(root / "s.toml"), "--out", str(root / "out"), "--workers", "1",
                                 "--report"])
    assert r.exit_code == 0, r.output
    return root / "out"


@pytest.fixture(scope="module")
def analysis_folder(rig_run, tmp_path_factory) -> Path:
    """`zerog analyse --report` on the rig run's own log (the built-in paper-rig, 2 s): its rig angles and torques."""
    from typer.testing import CliRunner

    from zerog.cli import app

    root = tmp_path_factory.mktemp("report-analysis")
    shutil.copy(rig_run / "timeseries.csv", root / "ground.csv")
    cols = "t=t_s, " + ", ".join(f"q{j}=q{j}_rig_rad, tau{j}=tau{j}_rig_Nm" for j in (1, 2, 3))
    r = CliRunner().invoke(app, ["analyse", str(root / "ground.csv"), "--scenario", "paper-rig", "--out",
                                 str(root / "out"), "--columns", cols, "--report"])
    assert r.exit_code in (0, 4), r.output
    return root / "out"


def _table_rows(page: str, table_id: str) -> list[list[str]]:
    body = re.search(rf'<table id="{table_id}">.*?<tbody>(.*?)</tbody>', page, re.S).group(1)
    return [[html_unescape(c) for c in re.findall(r"<td>(.*?)</td>", tr, re.S)]
            for tr in re.findall(r"<tr>(.*?)</tr>", body, re.S)]


def test_study_report_states_the_answer(study_folder):
    """The study's page: the admissible count of summary.json, the interpolated threshold of summary.json (parsed from
    the page as a number), every failed row of results.csv (read here with csv) with its message, percentiles of
    every objective column; and the report is the folder's, verified byte for byte."""
    import csv

    summary = json.loads((study_folder / "summary.json").read_text())
    assert "figures_error" not in summary and "admissible_map.png" in summary["figures"]
    page = (study_folder / "report.html").read_text(encoding="utf-8")
    adm = summary["admissible"]
    assert f"{adm['scenarios']} of {adm['of']} scenarios that ran" in page
    rows = {r[0]: r for r in _table_rows(page, "requirement-table")}
    want = summary["requirement"]["parameters"]["delta"]["threshold"]
    assert float(rows["delta"][2]) == pytest.approx(want, rel=1e-5)
    with open(study_folder / "results.csv", newline="") as fh:
        failed = [r for r in csv.DictReader(fh) if r["status"] != "ok"]
    assert len(failed) == 3
    shown = _table_rows(page, "failed-table")
    assert [r[0] for r in shown] == [r["id"] for r in failed]
    assert [r[-1] for r in shown] == [r["status"] for r in failed]
    pct = {r[0] for r in _table_rows(page, "percentile-table")}
    assert pct == set(summary["objectives"])
    assert report_html.verify(study_folder / "report.html", study_folder).matches


def test_analysis_report_states_the_answer(analysis_folder):
    """The analysis's page: each suspension's designed δ, every parameter summary.json calls not identifiable with
    its reason, the orbit verdict of summary.json, the residual rows per joint."""
    summary = json.loads((analysis_folder / "summary.json").read_text())
    page = (analysis_folder / "report.html").read_text(encoding="utf-8")
    idf = summary["identification"]
    sus = _table_rows(page, "suspension-table")
    assert len(sus) == len(idf["suspensions"])
    for row, s in zip(sus, idf["suspensions"]):
        assert float(row[2].rstrip(" %")) == pytest.approx(100 * s["unloading_error_design"], rel=1e-3)
    ni = {r[0]: r[-1] for r in _table_rows(page, "not-identified-table")} if idf["not_identifiable"] else {}
    assert ni == {p["name"]: p["reason"] for p in idf["not_identifiable"]}
    agrees = summary["orbit"]["model_agrees"]
    assert ("does NOT agree" in page) == (not agrees)
    assert len(_table_rows(page, "residual-table")) == len(summary["ground_torques"]["joints"])
    assert report_html.verify(analysis_folder / "report.html", analysis_folder).matches


def _check_folder_page(driver, page: Path, shots: Path, tag: str) -> None:
    from selenium.webdriver.support.ui import WebDriverWait

    n = page.read_text(encoding="utf-8").count('<img class="figure"')
    driver.get_log("browser")
    driver.get_log("performance")
    driver.get(page.resolve().as_uri())
    WebDriverWait(driver, 600).until(lambda d: d.execute_script(
        "return window.zerogReport && window.zerogReport.figuresDrawn + window.zerogReport.figuresFailed.length") == n)
    assert n > 0 and driver.execute_script("return window.zerogReport.figuresFailed") == []
    sizes = driver.execute_script("return Array.from(document.querySelectorAll('img.figure')).map("
                                  "function (i) { return [i.id, i.naturalWidth, i.getBoundingClientRect().width]; })")
    assert all(w > 100 and shown > 100 for _, w, shown in sizes), sizes
    assert [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")] == []
    assert driver.execute_script("return window.__zerogCsp") == []
    assert driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)") == []
    own = page.resolve().as_uri()
    assert [u for u in _requests(driver)
            if u != own and not u.startswith(("data:", "blob:", "about:", "chrome:", "chrome-untrusted:", "devtools:"))] == []
    driver.save_screenshot(str(shots / f"{tag}-top.png"))


def test_study_report_in_chromium(browser, study_folder, tmp_path):
    """The real study's report: every figure drawn, no console error, no request; the admissible count shown is
    summary.json's."""
    _check_folder_page(browser, study_folder / "report.html", tmp_path, "study")
    summary = json.loads((study_folder / "summary.json").read_text())
    text = browser.find_element("id", "admissible").text
    assert f"{summary['admissible']['scenarios']} of {summary['admissible']['of']}" in text
    browser.find_element("id", "failed").screenshot(str(tmp_path / "study-failed.png"))


def test_analysis_report_in_chromium(browser, analysis_folder, tmp_path):
    """The real analysis's report: every figure drawn (orbit prediction with its band, residuals), no console error,
    no request; the orbit verdict shown is summary.json's."""
    _check_folder_page(browser, analysis_folder / "report.html", tmp_path, "analysis")
    summary = json.loads((analysis_folder / "summary.json").read_text())
    text = browser.find_element("id", "orbit").text
    assert ("does NOT agree" in text) == (not summary["orbit"]["model_agrees"])
    browser.find_element("id", "orbit").screenshot(str(tmp_path / "analysis-orbit.png"))


def test_a_bound_no_rig_meets_is_said_in_words(tmp_path):
    """A derived |δ| bound of 6.8e-6 (what paper-rig-requirements derives) is called beyond any real rig, with the
    orbit peak torque per joint it was taken against: peak_error_Nm / peak_error_fraction of results.csv
    (0.0003/0.0125 = 0.024 N·m and 0.0002/0.01 = 0.02 N·m, by hand); a bound of 2e-3 is not."""
    study = 'name = "s"\nbase = "paper-rig"\nrequirements = ["peak_error_fraction <= 0.01"]\n' \
            '[[parameter]]\nname = "delta"\nkeys = ["rig.suspension[1].unloading_error"]\n' \
            'range = { from = -1e-5, to = 0.0, n = 2 }\n'
    for thr, beyond in ((-6.8e-6, True), (-2e-3, False)):
        folder = tmp_path / f"s{thr}"
        folder.mkdir()
        (folder / "study.json").write_text(json.dumps({"text": study, "base": "paper-rig"}))
        (folder / "results.csv").write_text("id,delta,peak_error_Nm_j1,peak_error_Nm_j2,peak_error_fraction_j1,"
                                            "peak_error_fraction_j2,status\n0,-1e-5,0.0003,0.0002,0.0125,0.01,ok\n")
        summary = {"study": "s", "plan": "grid", "requirement": {"method": "linear interpolation", "parameters": {
            "delta": {"threshold": thr, "admissible": "at or above the threshold", "at": {}, "boundary": [{}]}}}}
        (folder / "summary.json").write_text(json.dumps(summary))
        page = html_unescape(report_html.build(folder).decode())
        assert ("No real rig could meet this" in page) == beyond
        assert "joint 1: 0.024 N·m; joint 2: 0.02 N·m" in page


def test_study_tick_labels_never_overlap():
    """The study figures' axes (zerog.study.figures._ticks) on a 4.2-inch panel as the objective figures draw them:
    δ from -1.2e-5 to 0 (linear: one power of ten, at most 4 ticks), a bandwidth from 100 to 1000 Hz (log), and a
    quantity from 1e-7 to 3e-7: no two visible tick labels of one axis overlap (their drawn boxes, from
    matplotlib's renderer, are disjoint), and each axis shows at least two labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from zerog.study.figures import _ticks

    cases = [("x", False, (-1.2e-5, 0.0)), ("x", True, (100.0, 1000.0)), ("y", False, (1e-7, 3e-7)),
             ("x", True, (1.0, 1e4)), ("x", False, (0.0, 12345.0))]
    for which, log, (lo, hi) in cases:
        fig, ax = plt.subplots(figsize=(4.2, 3.3))
        v = np.geomspace(lo, hi, 20) if log else np.linspace(lo, hi, 20)
        ax.plot(v, v)
        if log:
            ax.set_xscale("log")
        _ticks(ax, which, log)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        labels = ax.get_xticklabels() if which == "x" else ax.get_yticklabels()
        lim = ax.get_xlim() if which == "x" else ax.get_ylim()
        ticks = ax.get_xticks() if which == "x" else ax.get_yticks()
        boxes = [lab.get_window_extent(r) for lab, t in zip(labels, ticks)
                 if lab.get_text() and min(lim) <= t <= max(lim)]
        assert len(boxes) >= 2, (which, log, lo, hi)
        boxes.sort(key=lambda b: b.x0 if which == "x" else b.y0)
        for a, b in zip(boxes, boxes[1:]):
            gap = (b.x0 - a.x1) if which == "x" else (b.y0 - a.y1)
            assert gap > 0, (which, log, lo, hi, [lab.get_text() for lab in labels])
        plt.close(fig)
