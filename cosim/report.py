"""report.html: one self-contained page of a run folder (an experiment's or a campaign's).

The page has its figures embedded (base64 PNG), its style inline, no script and no external URL;
its links are relative paths into the run folder (traces, tables, settings), so the folder can be
moved or zipped whole. It is written with the other reports of a run (cosim.experiment and
cosim.campaign `write_reports`): at completion and, for what has finished, at an interruption.

Experiment: the settings, Table 1 beside the paper's numbers (and table1.csv as it is), the trust
in the predictions and the landing feedback (per controller, and throw by throw for ours), Fig. 9,
the per-throw errors (errors.png), the flight paths of all throws with the mark (flights.png) and
links to the traces. Campaign: the settings, its maps (figures/*.png), summary.csv as a table,
the trust per controller, the per-throw errors and, when it keeps traces, their flight paths and
links.

The page is deterministic (no time stamp): a resumed run writes the same bytes as an
uninterrupted one with the same settings and folder.
"""
from __future__ import annotations

import base64
import csv
import html
import io
import math
import tomllib
from pathlib import Path

from cosim.figures import campaign_errors_figure, experiment_errors_figure, flights_figure, MAX_FLIGHTS
from cosim.files import write_text
from cosim.store import trace_path
from cosim.tables import LABELS, SERIES, series_stats
from cosim.trace import units_path
from cosim.trace_flight import CAMPAIGN_TRACE, Geometry, flight_of, load_trace

REPORT = "report.html"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_TABLE_ROWS = 2000        # rows of a CSV shown in the page (the file has them all)
MAX_TRACE_LINKS = 1000       # trace links listed
CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 0; color: #1d1d1f;
       background: #fafafa; line-height: 1.45; }
header { background: #23395d; color: #fff; padding: 18px 28px; }
header h1 { margin: 0 0 4px 0; font-size: 1.5em; }
header p { margin: 0; opacity: 0.9; }
nav { background: #e8ecf3; padding: 8px 28px; font-size: 0.92em; }
nav a { margin-right: 14px; color: #23395d; }
main { padding: 8px 28px 40px 28px; max-width: 1180px; }
section { background: #fff; border: 1px solid #dde2ea; border-radius: 6px; padding: 6px 18px 14px 18px;
          margin: 16px 0; }
h2 { font-size: 1.2em; border-bottom: 1px solid #dde2ea; padding-bottom: 4px; }
h3 { font-size: 1.0em; margin-bottom: 4px; }
table { border-collapse: collapse; font-size: 0.86em; margin: 6px 0 10px 0; }
th, td { border: 1px solid #ccd3de; padding: 3px 7px; text-align: right; white-space: nowrap; }
th { background: #eef1f6; white-space: normal; vertical-align: bottom; }
td.text, th.text { text-align: left; }
tr.paper td { background: #fff6e0; }
tr.mean td { font-weight: bold; }
.wide { overflow-x: auto; }
.status { display: inline-block; padding: 2px 9px; border-radius: 10px; font-weight: bold; }
.complete { background: #d8f0dc; color: #14591f; }
.incomplete { background: #fde2d8; color: #8a2a07; }
img { max-width: min(100%, 980px); height: auto; border: 1px solid #e3e6ea; }
figure { margin: 10px 0; }
figcaption { font-size: 0.88em; color: #444; }
code, pre { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, monospace; font-size: 0.88em; }
pre { background: #f3f5f8; padding: 8px; overflow-x: auto; }
ul.links { columns: 3; font-size: 0.9em; }
.settings { display: flex; flex-wrap: wrap; gap: 14px; }
.settings table { margin: 0; }
"""


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def png_data(path: Path) -> bytes:
    data = Path(path).read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        raise ValueError(f"{path} is not a PNG file; the report embeds PNG figures only")
    return data


def figure(path: Path, caption: str, alt: str | None = None) -> str:
    """The PNG at `path` embedded (base64) with its caption."""
    b64 = base64.b64encode(png_data(path)).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{b64}" alt="{esc(alt or caption)}">'
            f"<figcaption>{esc(caption)} (<code>{esc(path.name)}</code>)</figcaption></figure>")


def _attrs(**values) -> str:
    return "".join(f' {k.rstrip("_")}="{esc(v)}"' for k, v in values.items() if v)


def table(header: list, rows: list, *, id: str | None = None, text_columns: int = 0, row_classes=None) -> str:
    """An HTML table; every cell is the text given, escaped; the first `text_columns` columns are
    left-aligned."""
    def cls(i):
        return "text" if i < text_columns else None
    out = [f'<div class="wide"><table{_attrs(id=id)}>', "<thead><tr>"]
    out += [f"<th{_attrs(class_=cls(i))}>{esc(h)}</th>" for i, h in enumerate(header)]
    out.append("</tr></thead><tbody>")
    for j, r in enumerate(rows):
        out.append(f"<tr{_attrs(class_=(row_classes or {}).get(j))}>")
        out += [f"<td{_attrs(class_=cls(i))}>{esc(c)}</td>" for i, c in enumerate(r)]
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def read_csv(text: str) -> tuple[list, list]:
    rows = list(csv.reader(io.StringIO(text)))
    return (rows[0], rows[1:]) if rows else ([], [])


def csv_table(path: Path, *, id: str, limit: int = MAX_TABLE_ROWS) -> str:
    """The CSV file at `path` as a table, cell for cell as in the file (its first `limit` rows)."""
    header, rows = read_csv(Path(path).read_text())
    note = ""
    if len(rows) > limit:
        note = (f"<p>The first {limit} of {len(rows)} rows; all of them are in "
                f'<a href="{esc(path.name)}">{esc(path.name)}</a>.</p>')
        rows = rows[:limit]
    return table(header, rows, id=id, text_columns=0) + note


def markdown_table(text: str) -> tuple[list, list]:
    """Header and rows of the first pipe table in markdown `text` (e.g. table1.md)."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("|")]
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    cells = [c for c in cells if not all(set(x) <= set("-: ") and x for x in c)]
    return (cells[0], cells[1:]) if cells else ([], [])


def _flat(d: dict, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _flat(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v) if isinstance(v, float) else str(v)


def settings_section(path: Path) -> str:
    """The settings file as one key/value table per TOML table, and the file itself."""
    text = Path(path).read_text()
    data = tomllib.loads(text)
    parts = ['<div class="settings">']
    for name, values in data.items():
        if not isinstance(values, dict):
            continue
        rows = [(k, _value(v)) for k, v in _flat(values)]
        parts.append(f"<div><h3>[{esc(name)}]</h3>" + table(["key", "value"], rows, text_columns=2) + "</div>")
    parts.append("</div>")
    parts.append(f'<details><summary><a href="{esc(path.name)}">{esc(path.name)}</a> as written '
                 f"(repeat the run with <code>--config {esc(path.name)}</code>)</summary><pre>{esc(text)}</pre></details>")
    return "".join(parts)


def links(folder: Path, paths: list[Path], limit: int = MAX_TRACE_LINKS, total: int | None = None) -> str:
    """A list of links to files of the run folder, relative to it (only files that exist); `total`:
    how many such files there are when `paths` lists only the first of them."""
    folder = Path(folder)
    existing = [p for p in paths if p.is_file()]
    total = len(existing) if total is None else max(total, len(existing))
    items = [f'<li><a href="{esc(p.relative_to(folder).as_posix())}">{esc(p.relative_to(folder).as_posix())}</a></li>'
             for p in existing[:limit]]
    more = f"<p>and {total - limit} more in the folder.</p>" if total > limit else ""
    return f'<ul class="links">{"".join(items)}</ul>{more}' if items else "<p>(none)</p>"


def page(title: str, subtitle: str, sections: list[tuple[str, str, str]]) -> str:
    """The whole page: sections are (anchor, heading, body html)."""
    nav = " ".join(f'<a href="#sec-{esc(a)}">{esc(h)}</a>' for a, h, _ in sections)
    body = "\n".join(f'<section id="sec-{esc(a)}"><h2>{esc(h)}</h2>\n{b}\n</section>' for a, h, b in sections)
    return ("<!DOCTYPE html>\n"
            '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{esc(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
            f"<header><h1>{esc(title)}</h1><p>{subtitle}</p></header>\n<nav>{nav}</nav>\n"
            f"<main>\n{body}\n</main>\n</body>\n</html>\n")


# the bits of the FMU's trust_flags (controller_fmu_src/model_landing.h), as the pages name them
TRUST_BITS = ((1, "observer innovation high"), (2, "estimates not settled"), (4, "torque saturated"),
              (8, "landing bias not converged"), (16, "last landing contradicted its prediction"),
              (32, "observer fallback"), (64, "no prediction"))


def trust_text(flags) -> str:
    """trust_flags as words ('' for none; 'n/a' for a row without them)."""
    if flags is None or (isinstance(flags, float) and not math.isfinite(flags)) or int(flags) < 0:
        return "n/a"
    return ", ".join(name for bit, name in TRUST_BITS if int(flags) & bit) or "none"


def _num(v, digits=4, sign=True) -> str:
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return "n/a"
    return f"{v:+.{digits}f}" if sign else f"{v:.{digits}f}"


def trust_section(rows: list, names, per_throw: str | None = None, stats: dict | None = None) -> str:
    """How far the predictions were to be trusted: per controller the mean predicted sd
    (e_y_pred_sd), the share of hits that landed within 2 sd of their prediction, the landings that
    contradicted their prediction and the landing bias the last throw left (series_stats of
    `rows`, or `stats`: controller -> those figures); with per_throw the throws of that controller
    one by one (predicted ± sd, measured, residual, bias, flags)."""
    head = ["controller", "hits", "mean predicted sd (m)", "landed within 2 sd", "contradicted",
            "mean |pred - meas| (m)", "landing bias at the end (m)"]
    body = []
    for c in names:
        st = stats[c] if stats is not None else series_stats([r for r in rows if r["controller"] == c])
        body.append([LABELS.get(c, c), str(st["hits"]), _num(st["predicted_sd_mean_m"], sign=False),
                     _num(st["within_2sd"], 2, sign=False), str(st["contradicted"]),
                     _num(st["mean_abs_gap_m"], sign=False), _num(st["landing_bias_last_m"])])
    out = ("<p>e_y_pred_sd is the controller's own standard deviation of its predicted error (the learnt landing "
           "bias's uncertainty and the landing scatter, scaled up by the reasons in trust_flags); a landing beyond "
           "landing_jump_sigma of them contradicts the prediction. The landing feedback learns the bias of the "
           "prediction from the measured landings (off for the nominal and the paper's controllers).</p>"
           + table(head, body, id="trust", text_columns=1))
    if per_throw is not None:
        mine = sorted((r for r in rows if r["controller"] == per_throw), key=lambda r: (r["seed"], r["throw"]))
        several = len({r["seed"] for r in mine}) > 1
        head = (["seed"] if several else []) + ["No.", "predicted (m)", "± sd (m)", "measured (m)", "residual (m)",
                                                "landing bias after (m)", "trust flags"]
        body = [([str(r["seed"])] if several else []) + [
            str(r["throw"] + 1), _num(r.get("predicted_error_m")), _num(r.get("predicted_sd_m"), sign=False),
            _num(r.get("target_error_m")),
            _num(r.get("landing_residual_m")) if r.get("landing_updated") else "not learnt",
            _num(r.get("landing_bias_m")), trust_text(r.get("trust_flags"))] for r in mine[:MAX_TABLE_ROWS]]
        out += (f"<h3>{esc(LABELS.get(per_throw, per_throw))}, throw by throw</h3>"
                + table(head, body, id="trust-throws", text_columns=0))
    return out


def _status(done: int, total: int, what: str) -> str:
    if done >= total:
        return f'<span class="status complete">complete</span> {done} of {total} throws'
    return (f'<span class="status incomplete">incomplete</span> {done} of {total} throws finished; '
            f"complete the {what} with <code>--resume</code>")


def _flights(traces: list[tuple[str, str, Path]], scenario_of):
    """(label, controller, Flight) of each trace that reads, and the geometries they were judged
    with; a trace of another form is skipped (the page lists it all the same)."""
    out, geoms = [], []
    for label, controller, path in traces[:MAX_FLIGHTS]:
        try:
            trace = load_trace(path)
            geom = Geometry.of(scenario_of(path))
            out.append((label, controller, flight_of(trace, geom)))
        except (ValueError, OSError):
            continue
        if geom not in geoms:
            geoms.append(geom)
    return out, geoms


def experiment_report(folder: Path, rows: list, scenario, names=None, summ: dict | None = None) -> Path:
    """errors.png, flights.png and report.html of an experiment's run folder, from its rows (the
    finished throws) and the files write_reports has written before (tables, Fig. 9, traces; with
    several seeds the tables over the seeds). The throw-by-throw sections show the first seed."""
    folder = Path(folder)
    names = tuple(names or SERIES)
    n = scenario.experiment.n_throws
    seeds = scenario.experiment.seed_list
    several = len(seeds) > 1
    first = [r for r in rows if r["seed"] == seeds[0]]
    geom = Geometry.of(scenario)
    errors_png = experiment_errors_figure(first, n, folder / "errors.png")
    traces = [(f"{c}_{r['throw'] + 1:02d}", c, trace_path(folder, c, r["throw"], seeds[0] if several else None))
              for c in names for r in sorted((r for r in first if r["controller"] == c), key=lambda r: r["throw"])]
    traces = [t for t in traces if t[2].is_file()]
    flights, _ = _flights(traces, lambda _path: scenario)
    flights_png = flights_figure(flights, [geom], folder / "flights.png")

    done, total = len(rows), n * len(names) * len(seeds)
    stats = []
    for c in names:
        st = series_stats([r for r in rows if r["controller"] == c])
        f = lambda v, sign=True: "n/a" if not math.isfinite(v) else (f"{v:+.4f}" if sign else f"{v:.4f}")  # noqa: E731
        stats.append([LABELS.get(c, c), str(st["throws"]), str(st["completed"]), str(st["refused"]),
                      str(st["saturated"]), f(st["mean_m"]), f(st["std_m"], False), f(st["mean_abs_m"], False)])
    seed_text = f"seed {seeds[0]}" if not several else f"{len(seeds)} seeds ({_seed_list(seeds)}), each its own realisation"
    files = ["table1.md", "table1.csv", "summary.json", "results.parquet", "settings.toml", "run.json", "fig9.png",
             "errors.png", "flights.png"] + (["over_seeds.md", "over_seeds.csv", "seeds.csv"] if several else [])
    overview = (f"<p>{_status(done, total, 'experiment')}; {n} throws per controller, {esc(seed_text)}, the mark at "
                f"({geom.x_e:g}, {geom.y_e:g}) m. Target error e = y_e - y_hit (positive: the object hits below the "
                "mark); completed: the throws that ran (not refused); saturated: completed throws with a saturated "
                "sample.</p>"
                + table(["controller", "throws", "completed", "refused", "saturated", "mean e (m)", "std e (m)",
                         "mean |e| (m)"], stats, id="overview", text_columns=1)
                + "<h3>Files of this run</h3>" + links(folder, [folder / f for f in files]))
    sections = [("overview", "Overview", overview)]
    t1 = ""
    if (folder / "table1.md").is_file():
        head, body = markdown_table((folder / "table1.md").read_text())
        classes = {j: ("paper" if r and r[0] == "paper" else "mean" if r and r[0].startswith("mean") else None)
                   for j, r in enumerate(body)}
        t1 += ("<p>Release time, predicted and measured target error of every throw, mean ± sample std, and the "
               "paper's Table 1 in the last row.</p>" + table(head, body, id="table1", text_columns=1,
                                                              row_classes=classes))
    if (folder / "table1.csv").is_file():
        t1 += ('<details><summary>The same numbers as in <a href="table1.csv">table1.csv</a>, unrounded</summary>'
               + csv_table(folder / "table1.csv", id="table1-csv") + "</details>")
    sections.append(("table1", "Table 1" + (f" (seed {seeds[0]})" if several else ""), t1 or "<p>(not written yet)</p>"))
    sections.append(("trust", "Trust and landing feedback",
                     trust_section(rows, names, "proposed" if "proposed" in names else None)))
    if several and (folder / "over_seeds.md").is_file():
        head, body = markdown_table((folder / "over_seeds.md").read_text())
        per_seed = "".join(f'<li><a href="seeds/{seed}/table1.md">seed {seed}</a></li>' for seed in seeds
                           if (folder / "seeds" / str(seed) / "table1.md").is_file())
        sections.insert(1, ("over-seeds", "Over the seeds",
                            "<p>Per controller: the throws summed over the seeds, and the mean over the seeds ± the "
                            "spread across them (sample std) of each seed's figures; as in <a href=\"over_seeds.csv\">"
                            "over_seeds.csv</a>, per seed in <a href=\"seeds.csv\">seeds.csv</a>.</p>"
                            + table(head, body, id="over-seeds", text_columns=1)
                            + f"<p>Table 1 of each seed:</p><ul>{per_seed}</ul>"))
    if (folder / "fig9.png").is_file():
        sections.append(("fig9", "Fig. 9", figure(folder / "fig9.png", "Fig. 9: (a) reference and measured angles, "
                                                  "(b) the estimates, (c) the modified release time, of the proposed "
                                                  "throw whose release time was moved first")))
    sections.append(("errors", "Target error per throw",
                     figure(errors_png, "Measured target error per throw (filled), predicted (open), beside the "
                                        "paper's Table 1 (dotted)")))
    sections.append(("flights", "Flight paths",
                     figure(flights_png, f"The object's path from the release to the plane x = x_e of the "
                                         f"{len(flights)} throws with a trace, the mark and the hit points")))
    sections.append(("settings", "Settings", settings_section(folder / "settings.toml")))
    sections.append(("traces", "Traces", _traces_body(folder, traces)))
    html_text = page("Throwing robot: the experiment of Table 1", esc(f"run folder {folder.name}; settings from "
                                                                 f"settings.toml"), sections)
    write_text(folder / REPORT, html_text)
    return folder / REPORT


def _seed_list(seeds: list[int]) -> str:
    runs, start = [], seeds[0]
    for a, b in zip(seeds, seeds[1:] + [None]):
        if b != a + 1:
            runs.append(str(start) if start == a else f"{start}-{a}")
            start = b
    return ", ".join(runs)


def _traces_body(folder: Path, traces, total: int | None = None) -> str:
    if not traces:
        return "<p>No traces in this run.</p>"
    paths = [p for _, _, p in traces]
    return ("<p>One CSV per throw (fmpy's convention, a <code>time</code> column first; the units beside it in "
            "<code>.units.json</code>). Animate one with <code>cosim animate traces/NAME.csv</code>.</p>"
            + links(folder, paths, total=total) + "<details><summary>the units files</summary>"
            + links(folder, [units_path(p) for p in paths], total=total) + "</details>")


def campaign_report(folder: Path, digest, spec, figures: list, point_scenario) -> Path:
    """figures/errors.png (and figures/flights.png with traces) and report.html of a campaign's
    run folder, from the digest of its rows (cosim.tables.CampaignDigest: the count, the first
    rows' errors, the first traces). point_scenario(i): the scenario of point i (for the flight
    geometry)."""
    folder = Path(folder)
    fig_dir = folder / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    errors_png = campaign_errors_figure(digest.shown, spec, fig_dir / "errors.png", total=digest.count)
    traces = list(digest.traces) if spec.traces and (folder / "traces").is_dir() else []
    n_traces = None
    if len(traces) >= MAX_TRACE_LINKS:     # only the first are listed: count them all in the folder
        n_traces = sum(1 for p in (folder / "traces").iterdir() if p.suffix == ".csv" and CAMPAIGN_TRACE.match(p.name))
    flights_png = None
    if traces:
        def scenario_of(path):
            m = CAMPAIGN_TRACE.match(path.name)
            return point_scenario(int(m.group(1)))
        flights, geoms = _flights(traces, scenario_of)
        if flights:
            note = f" (the first {MAX_FLIGHTS})" if len(traces) > MAX_FLIGHTS else ""
            flights_png = flights_figure(flights, geoms, fig_dir / "flights.png", note=note)
    done, total = digest.count, spec.n_throws
    keys = ", ".join(spec.keys)
    overview = (f"<p>{_status(done, total, 'campaign')}: {len(spec.points)} points ({spec.kind} over {esc(keys)}) × "
                f"{len(spec.controllers)} controllers ({esc(', '.join(spec.controllers))}) × {spec.throws_per_point} "
                f"throws, estimates carried within a point; seed {spec.seed}.</p><h3>Files of this run</h3>"
                + links(folder, [folder / f for f in ("results.parquet", "summary.csv", "campaign.toml", "run.json")]
                        + sorted(fig_dir.glob("*.png"))))
    sections = [("overview", "Overview", overview)]
    maps = [p for p in figures if Path(p).is_file()]
    if maps:
        sections.append(("maps", "Maps", "".join(figure(Path(p), _map_caption(Path(p))) for p in maps)))
    else:
        sections.append(("maps", "Maps", "<p>A campaign gets maps for a grid over one or two keys; this one has "
                                         "none.</p>"))
    if (folder / "summary.csv").is_file():
        sections.append(("summary", "Summary per point and controller",
                         "<p>As in <a href=\"summary.csv\">summary.csv</a>: mean and sample std of e, mean |e|, the "
                         "share within 5 cm (a refused throw or one without a hit counts as outside), the mean "
                         "predicted sd, the share of hits within 2 sd of their prediction and the landing bias the "
                         "point's last throw left.</p>"
                         + csv_table(folder / "summary.csv", id="summary-csv")))
    sections.append(("trust", "Trust and landing feedback", trust_section([], spec.controllers, stats=digest.trust())))
    sections.append(("errors", "Target error per throw",
                     figure(errors_png, "The target error of every throw over its point number")))
    if flights_png is not None:
        sections.append(("flights", "Flight paths", figure(flights_png, "The object's path from the release to "
                                                                        "the plane x = x_e, the mark, the hit points")))
    sections.append(("settings", "Settings", settings_section(folder / "campaign.toml")))
    if spec.traces:
        sections.append(("traces", "Traces", _traces_body(folder, traces, n_traces)))
    html_text = page("Throwing robot: a campaign", esc(f"run folder {folder.name}; settings from campaign.toml"),
                     sections)
    write_text(folder / REPORT, html_text)
    return folder / REPORT


def _map_caption(path: Path) -> str:
    return {"campaign.png": "mean |e| and the share within 5 cm over the grid, per controller",
            "mean_abs_m.png": "mean |e| (m) per grid point, one panel per controller",
            "share_within_5cm.png": "share of the throws within 5 cm per grid point, one panel per controller"
            }.get(path.name, path.stem)
