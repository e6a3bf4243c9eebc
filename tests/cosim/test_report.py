"""report.html of a run folder (cosim.report): valid, self-contained HTML that embeds every figure
of the folder, whose tables are table1.csv / table1.md / summary.csv cell for cell, whose links
are relative paths that exist; an experiment's and a campaign's; rendered by headless Chromium
where one is installed."""
from __future__ import annotations

import base64
import csv
import io
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import cosim
import cosim.api as api
from cosim import experiment, report, store
from browser import browser, screenshot
from cosim.trace_flight import Geometry, flight_of, load_trace, scenario_for_trace

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}
CAMPAIGN = """
[campaign]
controllers = ["nominal", "proposed"]
throws_per_point = 2
seed = 3
traces = true
[campaign.grid]
"plant.belt_stiffness_Nm_per_rad" = [300.0, 500.0]
"""


class StrictPage(HTMLParser):
    """Checks what a browser would forgive: the doctype first, <html lang>, a UTF-8 charset, a
    title, every non-void element closed in order, unique ids; collects images, links, tables."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors = [], []
        self.doctype = None
        self.seen_start = False
        self.lang = self.charset = self.title = None
        self.images, self.links, self.ids, self.scripts = [], [], [], 0
        self.tables, self._table, self._row, self._cell = {}, None, None, None
        self._in_title = False

    def handle_decl(self, decl):
        if self.seen_start:
            self.errors.append("the doctype is not first")
        self.doctype = decl

    def handle_starttag(self, tag, attrs):
        self.seen_start = True
        a = dict(attrs)
        if "id" in a:
            self.ids.append(a["id"])
        if tag == "html":
            self.lang = a.get("lang")
        if tag == "meta" and "charset" in a:
            self.charset = a["charset"]
        if tag == "title":
            self._in_title = True
        if tag == "script":
            self.scripts += 1
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag == "a":
            self.links.append(a.get("href", ""))
        if tag in ("link", "iframe", "object", "embed"):
            self.errors.append(f"<{tag}> loads something from outside the page")
        for k, v in a.items():
            if k in ("src", "href") and v and re.match(r"^([a-z]+:)?//", v):
                self.errors.append(f"external URL {v}")
        if tag == "table":
            self._table = {"id": a.get("id"), "rows": []}
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()
            self.errors.append(f"<{tag}/> is not a void element")

    def handle_endtag(self, tag):
        if tag in VOID:
            self.errors.append(f"</{tag}> closes a void element")
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else 'nothing'}>")
            return
        self.stack.pop()
        if tag == "title":
            self._in_title = False
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self._table["rows"].append(self._row)
            self._row = None
        elif tag == "table" and self._table is not None:
            if self._table["id"]:
                self.tables[self._table["id"]] = self._table["rows"]
            self._table = None

    def handle_data(self, data):
        if self._in_title:
            self.title = (self.title or "") + data
        if self._cell is not None:
            self._cell.append(data)

    def check(self, text: str) -> "StrictPage":
        self.feed(text)
        self.close()
        if self.stack:
            self.errors.append(f"unclosed: {self.stack}")
        if (self.doctype or "").lower() != "doctype html":
            self.errors.append(f"doctype {self.doctype!r}")
        if not self.lang:
            self.errors.append("no <html lang>")
        if (self.charset or "").lower() != "utf-8":
            self.errors.append(f"charset {self.charset!r}")
        if not self.title:
            self.errors.append("no title")
        if self.scripts:
            self.errors.append("a script")
        if len(set(self.ids)) != len(self.ids):
            self.errors.append("duplicate ids")
        return self


@pytest.fixture(scope="module")
def run(fmu_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "run"
    return cosim.run_experiment(out=out, throws=3, fmu=fmu_file, progress=False)


@pytest.fixture(scope="module")
def page(run):
    text = (run.folder / report.REPORT).read_text(encoding="utf-8")
    return text, StrictPage().check(text)


@pytest.fixture(scope="module")
def campaign_run(fmu_file, tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    (folder / "c.toml").write_text(CAMPAIGN)
    return api.run_campaign(folder / "c.toml", out=folder / "out", workers=1, progress=False, fmu=fmu_file)


def _decoded(parser) -> list[bytes]:
    out = []
    for src in parser.images:
        assert src.startswith("data:image/png;base64,"), src[:40]
        out.append(base64.b64decode(src.split(",", 1)[1], validate=True))
    return out


def _links_exist(folder: Path, parser) -> None:
    for href in parser.links:
        if href.startswith("#"):
            assert href[1:] in parser.ids, href
        else:
            assert not Path(href).is_absolute() and ".." not in Path(href).parts, href
            assert (folder / href).is_file(), href


# --- the experiment's page -------------------------------------------------------------------------
def test_the_report_is_valid_self_contained_html(run, page):
    text, parser = page
    assert parser.errors == []
    assert "http://" not in text and "https://" not in text and "<script" not in text.lower()
    assert "report.html" in experiment.OUTPUTS


def test_the_report_embeds_every_figure_of_the_run_folder(run, page):
    _, parser = page
    files = sorted(run.folder.glob("*.png"))
    assert {p.name for p in files} == {"fig9.png", "errors.png", "flights.png"}
    embedded = _decoded(parser)
    assert len(embedded) == len(files)
    assert sorted(embedded) == sorted(p.read_bytes() for p in files)
    for data in embedded:
        assert data.startswith(report.PNG_SIGNATURE)
        with Image.open(io.BytesIO(data)) as im:
            im.verify()


def test_the_reports_table_is_table1_csv_cell_for_cell(run, page):
    _, parser = page
    with open(run.folder / "table1.csv", newline="") as f:
        expected = list(csv.reader(f))
    assert parser.tables["table1-csv"] == expected
    assert len(expected) == 1 + run.n_throws
    # and the rounded Table 1 beside the paper's numbers is table1.md's table
    head, body = report.markdown_table((run.folder / "table1.md").read_text())
    assert parser.tables["table1"] == [head] + body
    assert parser.tables["table1"][-1][0] == "paper"


def test_the_reports_links_to_the_traces_are_relative_and_exist(run, page):
    _, parser = page
    _links_exist(run.folder, parser)
    traces = sorted(p.relative_to(run.folder).as_posix() for p in (run.folder / "traces").glob("*.csv"))
    assert traces and set(traces) <= set(parser.links)


def test_the_flight_paths_end_on_the_plane_at_the_measured_errors(run):
    """flights.png is drawn from the traces with the animation's flight: its hit points are the
    throws' measured target errors."""
    from cosim.scenario import load_scenario
    geom = Geometry.of(load_scenario(run.folder / "settings.toml"))
    for r in run.rows:
        path = store.trace_path(run.folder, r["controller"], r["throw"])
        if r["flight_status"] == "hit":
            fl = flight_of(load_trace(path), geom)
            assert geom.y_e - fl.hit[2] == pytest.approx(r["target_error_m"], abs=1e-12)


def test_an_interrupted_run_has_a_report_of_what_finished(run, tmp_path):
    """The report is written with the other reports from the rows so far (here: a copy of the run
    folder with the rows of two throws), and says the run is incomplete."""
    from cosim.scenario import load_scenario
    folder = tmp_path / "part"
    shutil.copytree(run.folder, folder)
    rows = sorted(run.rows, key=lambda r: (r["controller"], r["throw"]))[:2]
    experiment.write_reports(folder, rows, load_scenario(folder / "settings.toml"))
    text = (folder / report.REPORT).read_text()
    assert StrictPage().check(text).errors == []
    assert "status incomplete" in text and f"2 of {3 * run.n_throws} throws" in text and "--resume" in text


# --- the campaign's page ---------------------------------------------------------------------------
def test_the_campaign_report_has_its_maps_summary_and_flights(campaign_run):
    folder = campaign_run.folder
    text = (folder / report.REPORT).read_text(encoding="utf-8")
    parser = StrictPage().check(text)
    assert parser.errors == []
    files = sorted((folder / "figures").glob("*.png"))
    assert {p.name for p in files} == {"campaign.png", "errors.png", "flights.png"}
    assert sorted(_decoded(parser)) == sorted(p.read_bytes() for p in files)
    with open(folder / "summary.csv", newline="") as f:
        assert parser.tables["summary-csv"] == list(csv.reader(f))
    _links_exist(folder, parser)
    assert len([h for h in parser.links if h.startswith("traces/") and h.endswith(".csv")]) == 8


def test_a_campaign_trace_animates_with_its_points_settings(campaign_run, tmp_path, capsys):
    from cosim.cli import main
    trace = campaign_run.folder / "traces" / "p00001_proposed_0002.csv"
    assert main(["animate", str(trace), "--out", str(tmp_path / "c.gif"), "--stride", "40", "--dpi", "30"]) == 0
    scenario = scenario_for_trace(trace)
    assert scenario.plant.belt_stiffness_Nm_per_rad == 500.0 and "point 1" in scenario.source


# --- a browser ---------------------------------------------------------------------------------------
@pytest.mark.skipif(browser() is None, reason="no Chromium or Chrome binary found (chromium, chromium-browser, "
                                               "google-chrome): apt-get install chromium")
def test_headless_chromium_renders_the_report(run, tmp_path):
    png = tmp_path / "report.png"
    done = screenshot(run.folder / report.REPORT, png, 1200, 1600)
    assert done.returncode == 0 and png.is_file(), done.stderr[-2000:]
    with Image.open(png) as im:
        assert im.size == (1200, 1600)
        rgb = im.convert("RGB")
        colours = rgb.getcolors(maxcolors=1 << 20)
        # not blank: the header's dark band, text and the embedded figures give many colours
        assert colours is not None and len(colours) > 200
        top = np.asarray(rgb.crop((0, 0, 1200, 40)).convert("L"), dtype=float)
        assert top.mean() < 120, "the dark header is rendered"
