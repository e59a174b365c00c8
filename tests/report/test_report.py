"""The campaign report on the shipped stand-in campaign: every section and figure is
written and referenced, the page renders in a headless browser with every image
loaded, ``--json`` lists what was written, and campaigns that stopped early or failed to
report still come out right."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from plugdem.calibration import Campaign, parse_plan
from plugdem.calibration.plan import example_plans
from plugdem.runner import SerialExecutor

from . import _browser

PRESET = example_plans()["standin"].parent / "presets" / "standin.toml"

# figure kinds each stage type must give on the stand-in campaign
EXPECTED = {
    ("angle", "screening"): {"pareto"},
    ("angle", "ascent"): {"path"},
    ("angle", "rsm"): {"contours", "surface3d", "predicted_actual", "diagnostics"},
    ("angle", "verify"): {"verification"},
    ("slide", "rsm"): {"response1d", "predicted_actual", "diagnostics"},
    ("slide", "verify"): {"verification"},
    ("slide", "joint"): {"overlay"},
    ("posterior", "rsm"): {"contours", "surface3d", "predicted_actual", "diagnostics"},
    ("posterior", "bayes"): {"corner", "intervals", "loo", "sobol", "traces", "verification"},
    ("posterior", "y1_only"): {"corner", "intervals", "loo", "sobol", "traces",
                               "verification"},
}
# figures of sections that are not stages
EXPECTED_OTHER = {"study": {"study_errors"}}


def app(*modules) -> typer.Typer:
    a = typer.Typer()
    for m in modules:
        m.register(a)
    return a


def runner_cli():
    from plugdem.cli import runner as cli

    return cli


def report_cli():
    from plugdem.cli import report as cli

    return cli


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """The shipped example through `plugdem calibrate` (which writes the report), then
    `plugdem report DIR --json` into a second file."""
    out = tmp_path_factory.mktemp("report") / "standin"
    res = CliRunner().invoke(app(runner_cli()), ["calibrate", "--example", "standin", "--out",
                                                 str(out), "--workers", "0", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    rep = CliRunner().invoke(app(report_cli()), [str(out), "--json", "--out",
                                                 str(out / "again" / "report.html")])
    assert rep.exit_code == 0, rep.output
    return out, summary, json.loads(rep.stdout)


def test_calibrate_writes_the_report(campaign):
    out, summary, _ = campaign
    assert summary["report"]["error"] is None
    html = Path(summary["report"]["html"])
    assert html == out / "report" / "report.html" and html.stat().st_size > 20_000
    assert (out / "report" / "figures").is_dir()


def test_every_section_and_figure(campaign):
    out, _, doc = campaign
    html_path = Path(doc["html"])
    page = html_path.read_text()
    assert doc["warnings"] == []
    sections = {(s["block"], s["stage"]): s for s in doc["sections"] if s["stage"]}
    figures = {f["id"]: f for f in doc["figures"]}
    for key, kinds in EXPECTED.items():
        sec = sections[key]
        assert sec["status"] == "done", key
        got = {figures[i]["kind"] for i in sec["figures"]}
        assert kinds <= got, (key, kinds - got)
    for sid, kinds in EXPECTED_OTHER.items():
        sec = next(s for s in doc["sections"] if s["id"] == sid)
        assert kinds <= {figures[i]["kind"] for i in sec["figures"]}, sid
    for block in ("angle", "slide", "check", "posterior"):
        sec = next(s for s in doc["sections"] if s["id"] == f"{block}-experiment")
        assert [figures[i]["kind"] for i in sec["figures"]] == ["standin_signal"]
    ids = [s["id"] for s in doc["sections"]]
    assert ids[0] == "summary" and "study" in ids and ids[-1] == "about"
    for f in doc["figures"]:
        path = html_path.parent / f["file"]
        assert path.is_file() and path.stat().st_size > 2000, f
        assert f'src="{f["file"]}"' in page, f["file"]
        if f["svg"]:
            assert (html_path.parent / f["svg"]).stat().st_size > 2000
            assert f'href="{f["svg"]}"' in page
    assert len(re.findall(r"<img ", page)) == len(doc["figures"]) >= 35
    for sid in ids:
        assert f'id="{sid}"' in page and f'href="#{sid}"' in page


def test_tables_and_text(campaign):
    _, _, doc = campaign
    page = Path(doc["html"]).read_text()
    for text in ("ANOVA of y1", "Model equation", "Coded units", "Actual units",
                 "Pareto chart", "Dashed line: t(0.975, 4) × SE", "Verification runs",
                 "Joint optimum",
                 "Posterior summary", "Posterior correlations", "Surrogate error",
                 "Sobol&#x27; indices of the surrogates beside", "Beside the response-surface "
                 "optimum", "Cannot identify.", "x.c</b>: posterior std",
                 "Comparison with the reference study", "single-root shear force"):
        assert text in page, text
    # the study's table: a stand-in campaign measures none of the study's responses
    study = page[page.index('id="study"'):page.index('id="about"')]
    assert study.count("not run") >= 7
    assert "2.84 N" in study and "45.19 deg" in study and "0.70 %" in study
    assert "4.45 N" in study and "4.22 %" in study


def test_browser_shows_every_figure(campaign, tmp_path):
    """Headless Chromium (/usr/bin/chromium here) loads the page: every <img> decodes and
    is laid out at a visible size; in a screenshot of the top of the page, and in one of
    a contact sheet of all figures, each figure's box holds a painted chart (varied,
    inked pixels), not a blank frame."""
    if _browser.chromium() is None:
        pytest.skip("chromium is not installed (apt-get install -y chromium): the headless "
                    "render check is skipped")
    _, _, doc = campaign
    html = Path(doc["html"])
    status = _browser.image_status(html, tmp_path / "profile")
    assert status["total"] == len(doc["figures"]), status["failed"]
    assert status["loaded"] == status["total"], status["failed"]
    assert status["shown"] == status["total"], status["failed"]
    for sid in ("summary", "angle-screening", "posterior-bayes", "study"):
        assert f'id="{sid}"' in status["dom"]
    srcs = [i["src"] for i in status["images"]]
    assert all(any(s.endswith(f["file"][-60:]) for s in srcs) for f in doc["figures"])

    shot = _browser.screenshot(html, tmp_path / "shot.png", tmp_path / "profile2")
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    assert img.shape[:2] == (_browser.WINDOW[1], _browser.WINDOW[0])
    gray = img.mean(axis=2)
    assert (gray < 0.5).mean() > 0.01  # text and figures, not a blank page
    inside = [i for i in status["images"] if i["y"] + i["h"] <= img.shape[0] - 2]
    assert len(inside) >= 2, "no figure in the first screen: the layout changed"
    for i in inside:
        spread, ink = _browser.painted(img, i)
        assert spread > 0.05 and ink > 0.01, i

    # every figure, as Chromium paints it: the page with all but the figures hidden and
    # the figures side by side, one screenshot
    sheet = _browser.image_status(html, tmp_path / "profile3", sheet=True)
    assert sheet["shown"] == sheet["total"] == len(doc["figures"]), sheet["failed"]
    img = imread(_browser.sheet_screenshot(html, tmp_path / "sheet.png",
                                           tmp_path / "profile4"))[..., :3]
    assert max(i["y"] + i["h"] for i in sheet["images"]) <= img.shape[0] - 2
    blank = []
    for i in sheet["images"]:
        spread, ink = _browser.painted(img, i)
        if not (spread > 0.05 and ink > 0.01):
            blank.append((i["src"], round(spread, 3), round(ink, 4)))
    assert not blank, blank


def test_embedded_page_is_one_file(campaign, tmp_path):
    out, _, _ = campaign
    res = CliRunner().invoke(app(report_cli()), [str(out), "--embed", "--no-svg", "--out",
                                                 str(tmp_path / "one.html")])
    assert res.exit_code == 0, res.output
    page = (tmp_path / "one.html").read_text()
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "figures/" not in "".join(srcs) and ".svg" not in page
    if _browser.chromium() is not None:
        moved = tmp_path / "elsewhere" / "one.html"
        moved.parent.mkdir()
        moved.write_text(page)  # no figures folder beside it
        status = _browser.image_status(moved, tmp_path / "profile")
        assert status["loaded"] == status["shown"] == status["total"] == len(srcs)


STOPPING = f"""
name = "stopping"
preset = "{PRESET}"
seed = 3

[[calibration]]
name = "angle"
experiment = "standin"
settings = {{ noise = 0.05, fail_above = 0.3 }}
response = {{ name = "y1", target = 48.0, spread = 0.3, units = "deg" }}
factors = [{{ name = "x.a", low = -0.6, high = 0.2 }}, {{ name = "x.b", low = -0.6, high = 0.2 }}]

[[calibration.stages]]
type = "rsm"
centre_points = 3

[[calibration.stages]]
type = "optimise"

[[calibration.stages]]
type = "verify"

[[calibration]]
name = "repose"
experiment = "standin"
response = {{ name = "y2", target = 24.0, spread = 0.2 }}
factors = [{{ name = "x.c", low = 0.0, high = 1.0 }}]

[[calibration.stages]]
type = "rsm"
design = "full_factorial"
"""


def test_a_stopped_campaign_still_renders(tmp_path):
    import tomllib

    plan = parse_plan(tomllib.loads(STOPPING), "stopping.toml", STOPPING)
    res = Campaign(plan, tmp_path / "c", SerialExecutor()).run()
    assert res.exit_code == 1  # a run beyond fail_above stops the rsm stage
    rep = CliRunner().invoke(app(report_cli()), [str(tmp_path / "c"), "--json"])
    assert rep.exit_code == 0, rep.output
    doc = json.loads(rep.stdout)
    status = {(s["block"], s["stage"]): s["status"] for s in doc["sections"] if s["stage"]}
    assert status == {("angle", "rsm"): "stopped", ("angle", "optimise"): "not run",
                      ("angle", "verify"): "not run", ("repose", "rsm"): "not run"}
    page = Path(doc["html"]).read_text()
    assert page.count("not run: the campaign has not reached this stage") == 3
    assert "more than the failure policy allows" in page
    exp = next(s for s in doc["sections"] if s["id"] == "repose-experiment")
    assert exp["status"] == "not run"
    human = CliRunner().invoke(app(report_cli()), [str(tmp_path / "c")])
    assert "report written to" in human.stdout and "not run" in human.stdout


def test_a_failing_report_never_fails_the_campaign(tmp_path, monkeypatch):
    import plugdem.report

    def boom(*a, **k):
        raise RuntimeError("no figures today")

    monkeypatch.setattr(plugdem.report, "build_report", boom)
    plan = tmp_path / "plan.toml"
    plan.write_text(STOPPING.split("[[calibration]]\nname = \"repose\"")[0]
                    .replace(", fail_above = 0.3", "").replace('type = "verify"',
                                                               'type = "verify"\nreplicates = 1'))
    res = CliRunner().invoke(app(runner_cli()), ["calibrate", str(plan), "--out",
                                                 str(tmp_path / "c"), "--workers", "0"])
    assert res.exit_code == 0, res.output
    assert "the report could not be written (RuntimeError: no figures today)" in res.stderr
    assert not (tmp_path / "c" / "report").exists()


def test_bad_folder_is_exit_code_2(tmp_path):
    res = CliRunner().invoke(app(report_cli()), [str(tmp_path / "nope")])
    assert res.exit_code == 2 and "no campaign store" in res.stderr
