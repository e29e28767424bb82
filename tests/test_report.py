"""Exports and reports: the numbers are the computed ones, images embedded, parameter sets reload,
interrupted exports leave the previous results whole, and the HTML renders in a real browser."""
import base64
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import yaml

from legopt.errors import ProblemError
from legopt.output import export as export_mod
from legopt.output import files as files_mod
from legopt.output.report import fmt, fmt_sigma
from legopt import load
from legopt.solving.solution import verify
from legopt.solving.strategy import solve


def legopt(*args, cwd):
    return subprocess.run([sys.executable, "-m", "legopt", *args], cwd=cwd, capture_output=True, text=True)


class Tables(HTMLParser):
    """Every <table> of a page as a list of rows of cell texts, and every <img src>."""

    def __init__(self):
        super().__init__()
        self.tables, self.images, self._cell = [], [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag == "img":
            self.images.append(dict(attrs)["src"])

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.tables[-1][-1].append(self._cell)
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


@pytest.fixture(scope="module", params=["ideal-leg", "knee-extension"])
def exported(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    r = legopt("solve", request.param, "--starts", "2", "--out", "out", "--json", cwd=d)
    assert r.returncode == 0, r.stderr
    return request.param, d, d / "out", json.loads(r.stdout)


@pytest.mark.slow
@pytest.mark.subprocess
def test_result_json_is_what_json_printed(exported):
    name, _, out, printed = exported
    saved = json.loads((out / "result.json").read_text())
    assert saved == printed
    assert saved["status"] == "solved" and saved["problem"] == name


@pytest.mark.slow
@pytest.mark.subprocess
def test_report_numbers_are_the_computed_ones(exported):
    name, _, out, res = exported
    page = Tables()
    page.feed((out / "report.html").read_text())
    by_header = {tuple(t[0]): t[1:] for t in page.tables}
    params = {row[0]: row for row in by_header[("parameter", "unit", "baseline", "start", "optimum", "change", "role")]}
    problem = load(name)
    built = problem.baseline_values()
    for f in problem.free:
        assert params[f.name][4] == fmt(res["parameters"][f.name])      # the optimum, as solved
        assert params[f.name][2] == fmt(built[f.name])                   # the baseline, the robot as built
        assert params[f.name][3] == fmt(f.init)                          # the solver's start
        assert params[f.name][1] == problem.unit(f.name)
    shock = {row[0]: row for row in by_header[("scenario", "baseline σ_max", "optimum σ_max")]}
    assert shock["worst case"][2] == fmt_sigma(res["sigma_max"])
    base = verify(problem, built)
    assert shock["worst case"][1] == fmt_sigma(base.sigma_max)
    checks = dict((r[0], r[1]) for r in by_header[("check", "value")])
    assert checks["IPOPT return status"] == res["ipopt_status"]
    assert checks["solver iterations"] == str(res["iterations"])
    assert checks["solver"].startswith(res["solver"].replace("-", "–"))
    assert checks["σ_max, independent joint-space route + numpy SVD"] == fmt_sigma(res["sigma_max"])
    assert checks["starts accepted (verified and certified)"] == f"{res['starts']['converged']} of 2"
    cons = {row[0]: row for row in by_header[("constraint", "baseline", "optimum", "limit", "at the optimum")]}
    for c in res["constraints"]:
        assert cons[c["constraint"]][2] == fmt(c["value"])
        assert cons[c["constraint"]][4] == ("active" if c["active"] else "satisfied")
    if name == "knee-extension":
        assert cons["m1 + 4 + dead_mass <= 6.6"][4] == "active"
        assert cons["0 ≤ extension ≤ 0.08"][4] == "active (at a bound)"
    md = (out / "report.md").read_text()
    assert fmt_sigma(res["sigma_max"]) in md and res["ipopt_status"] in md


@pytest.mark.subprocess
def test_report_html_is_self_contained_with_every_figure_embedded(exported):
    _, _, out, _ = exported
    page = Tables()
    text = (out / "report.html").read_text()
    page.feed(text)
    assert len(page.images) == 4
    for src in page.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r'(src|href)="(?!data:)', text)             # nothing fetched from outside
    for f in export_mod.FILES:
        assert (out / f).is_file()
    assert not list(out.glob(".*"))                                   # no staging or backup left


@pytest.mark.subprocess
def test_params_yaml_names_the_problem_units_and_hash(exported):
    name, _, out, res = exported
    doc = yaml.safe_load((out / "params.yaml").read_text())
    problem = load(name)
    assert doc["problem"] == name
    assert doc["problem_hash"] == "sha256:" + hashlib.sha256(problem.text.encode()).hexdigest()
    assert doc["parameters"]["ankle_angle"]["unit"] == "deg"
    assert set(doc["parameters"]) == set(problem.parameter_names)
    assert {n for n, e in doc["parameters"].items() if e["free"]} == {f.name for f in problem.free}


@pytest.mark.subprocess
def test_parameter_set_reloads_to_the_same_sigma(exported):
    name, d, out, res = exported
    r = legopt("evaluate", name, "--params", str(out / "params.yaml"), "--json", cwd=d)
    assert r.returncode == 0, r.stderr
    assert abs(json.loads(r.stdout)["sigma_max"] - res["sigma_max"]) <= 1e-9
    assert r.stderr == ""                                              # problem unchanged: no warning


@pytest.mark.slow
@pytest.mark.subprocess
def test_solve_can_start_from_an_exported_parameter_set(exported):
    name, d, out, res = exported
    r = legopt("solve", name, "--init", str(out / "params.yaml"), "--json", cwd=d)
    assert r.returncode == 0, r.stderr
    again = json.loads(r.stdout)
    assert again["status"] == "solved"
    assert abs(again["sigma_max"] - res["sigma_max"]) <= 1e-8
    if name == "knee-extension":      # a warm start helps a regular optimum; at ideal-leg's R = 0 it does not
        cold = json.loads(legopt("solve", name, "--json", cwd=d).stdout)        # from the problem's own start
        assert again["iterations"] <= cold["iterations"]


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_changed_problem_file_is_reported_when_reloading(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text(load("knee-extension").text)
    assert legopt("solve", str(f), "--out", "o", cwd=tmp_path).returncode == 0
    f.write_text(f.read_text().replace("max: 105", "max: 104"))
    r = legopt("evaluate", str(f), "--params", "o/params.yaml", cwd=tmp_path)
    assert r.returncode == 0 and "has changed since this parameter set was exported" in r.stderr


@pytest.mark.subprocess
def test_a_parameter_set_of_another_problem_is_refused(exported, tmp_path):
    name, _, out, _ = exported
    other = "knee-extension" if name == "ideal-leg" else "ideal-leg"
    r = legopt("evaluate", other, "--params", str(out / "params.yaml"), cwd=tmp_path)
    assert r.returncode == 2 and "is a parameter set of another problem" in r.stderr and "(--force)" in r.stderr


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.slow
@pytest.mark.subprocess
def test_another_problems_results_are_not_overwritten_without_force(tmp_path):
    assert legopt("solve", "ideal-leg", "--out", "o", cwd=tmp_path).returncode == 0
    before = _snapshot(tmp_path / "o")
    r = legopt("solve", "knee-extension", "--out", "o", cwd=tmp_path)
    assert r.returncode == 2 and "holds results of problem 'ideal-leg'" in r.stderr and "--force" in r.stderr
    assert _snapshot(tmp_path / "o") == before
    assert legopt("solve", "knee-extension", "--out", "o", "--force", cwd=tmp_path).returncode == 0
    assert yaml.safe_load((tmp_path / "o" / "params.yaml").read_text())["problem"] == "knee-extension"


@pytest.fixture(scope="module")
def first_export_and_second_solution(tmp_path_factory):
    """Made once per module: a folder with an export of knee-extension, and a second solution."""
    first = tmp_path_factory.mktemp("first") / "o"
    export_mod.export(solve(load("knee-extension")), first)
    return first, solve(load("knee-extension").with_settings({"m1": "1.9"}, source="settings"))


@pytest.fixture
def previous(tmp_path, first_export_and_second_solution):
    """A folder of this test's own holding a first export, and a second solution to export over it."""
    first, second = first_export_and_second_solution
    out = tmp_path / "o"
    shutil.copytree(first, out)
    return out, _snapshot(out), second


@pytest.mark.slow
def test_a_failure_while_writing_files_leaves_the_previous_results_intact(previous, monkeypatch):
    out, before, second = previous

    def half(sol, folder, *_):           # writes result.json, then dies before the report and params.yaml
        (folder / "result.json").write_text("{}")
        raise KeyboardInterrupt("simulated interruption between files")
    monkeypatch.setattr(export_mod, "write_files", half)
    with pytest.raises(KeyboardInterrupt):
        export_mod.export(second, out)
    assert _snapshot(out) == before


@pytest.mark.slow
def test_a_failure_while_moving_files_in_rolls_back(previous, monkeypatch):
    out, before, second = previous
    real, calls = os.replace, []

    def flaky(src, dst):
        if ".legopt-staging-" in str(src) and ".legopt-old" not in str(dst):
            calls.append(dst)                            # a new file moving in (old ones are kept by links)
            if len(calls) == 3:                          # two new ones in, the third failing
                raise OSError("simulated failure between files")
        return real(src, dst)
    monkeypatch.setattr(files_mod.os, "replace", flaky)
    with pytest.raises(ProblemError, match="simulated failure between files; the commit was rolled back"):
        export_mod.export(second, out)
    assert _snapshot(out) == before


@pytest.mark.slow
def test_a_completed_export_replaces_every_file(previous):
    out, before, second = previous
    export_mod.export(second, out)
    after = _snapshot(out)
    assert set(after) == set(before) and all(after[k] != before[k] for k in ("result.json", "params.yaml", "report.html"))


def _browser():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.skipif(_browser() is None and not os.environ.get("LEGOPT_REQUIRE_BROWSER"),
                    reason="no headless browser here; .ci/run installs Debian's chromium and sets LEGOPT_REQUIRE_BROWSER")
@pytest.mark.slow
@pytest.mark.subprocess
def test_report_renders_in_a_headless_browser(exported, tmp_path):
    browser = _browser()
    assert browser, "LEGOPT_REQUIRE_BROWSER is set but no chromium is installed"
    _, _, out, _ = exported
    shot = tmp_path / "report.png"
    r = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                        "--disable-background-networking", "--disable-component-update", "--disable-sync",
                        f"--user-data-dir={tmp_path / 'profile'}", "--hide-scrollbars", "--window-size=1100,2600",
                        f"--screenshot={shot}", (out / "report.html").as_uri()],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    from matplotlib.image import imread
    img = imread(shot)
    assert img.shape[0] >= 2000 and img.shape[1] >= 1000
    assert img[..., :3].std() > 0.05                    # not a blank page: text, tables and figures drew
    keep = os.environ.get("LEGOPT_SCREENSHOT_DIR")
    if keep:
        shutil.copy(shot, Path(keep) / f"{out.parent.name}-report.png")
