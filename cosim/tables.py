"""The tables a run folder gets from its rows, as pure functions of the rows (so a resumed run
writes the same bytes as an uninterrupted one): the experiment's Table 1 beside the paper's
published numbers and its summary; a campaign's summary per point and controller."""
from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from cosim.presets import LABELS, SERIES

if TYPE_CHECKING:
    from cosim.campaign_file import CampaignSpec

# Table 1 of the paper: nominal measured; proposed predicted, measured (m)
PAPER_TABLE1 = {
    "nominal_release": 0.324, "proposed_release": 0.312,
    "nominal": [-0.210, -0.375, -0.185, -0.185, -0.255, -0.335, -0.250, -0.265, -0.373, -0.455],
    "proposed_predicted": [-0.305, -0.108, -0.161, -0.123, -0.295, -0.046, -0.175, -0.206, -0.201, -0.250],
    "proposed_measured": [-0.085, -0.120, -0.085, -0.133, -0.065, -0.165, -0.165, -0.250, -0.150, -0.235],
}


def mean_std(values) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1), ignoring NaN (throws that missed the plane)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0


def sorted_rows(rows) -> list:
    order = {name: i for i, name in enumerate(SERIES)}
    return sorted(rows, key=lambda r: (r["point"], order.get(r["controller"], 99), r["controller"], r["throw"]))


# the columns of the proposed controller's trust after those of the paper's Table 1 (the FMU's
# e_y_pred_sd, trust_flags and the landing bias it learnt; docs/design.md section 10)
TRUST_COLUMNS = (("predicted_sd_m", "predicted_sd_m", math.nan), ("trust_flags", "trust_flags", -1),
                 ("landing_bias_m", "landing_bias_m", math.nan))


def table1_rows(rows, n_throws: int) -> list[dict]:
    """One row per throw number; a throw that was not run (an interrupted experiment) is NaN. The
    columns of the paper's table first, then the proposed controller's trust (TRUST_COLUMNS)."""
    by = {(r["controller"], r["throw"]): r for r in rows}
    out = []
    for i in range(n_throws):
        row = {"no": i + 1}
        for name in SERIES:
            r = by.get((name, i))
            row[f"{name}_release_s"] = r["release_s"] if r else math.nan
            row[f"{name}_predicted_m"] = r["predicted_error_m"] if r else math.nan
            row[f"{name}_measured_m"] = r["target_error_m"] if r else math.nan
            row[f"{name}_status"] = r["flight_status"] if r else "not run"
        r = by.get(("proposed", i))
        for column, key, missing in TRUST_COLUMNS:
            value = r.get(key) if r else None
            row[f"proposed_{column}"] = missing if value is None else value
        out.append(row)
    return out


def _fmt(v, digits=3):
    return "miss" if not np.isfinite(v) else f"{v:+.{digits}f}"


def _ms(values) -> str:
    m, s = mean_std(values)
    return "n/a" if not np.isfinite(m) else f"{m:+.3f} ± {s:.3f}"


def table1_markdown(rows, n_throws: int) -> str:
    """Table 1 beside the paper's figures: release time, predicted and measured target error of
    each controller per throw, mean ± sample std, and the paper's row."""
    t = table1_rows(rows, n_throws)
    head = ["No."]
    for name in SERIES:
        head += [f"{LABELS[name]} release (s)"] + ([] if name == "nominal" else [f"{LABELS[name]} predicted (m)"]) \
            + [f"{LABELS[name]} measured (m)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cells(r, name):
        if r[f"{name}_status"] == "refused":
            return ["refused"] * (2 if name == "nominal" else 3)
        if not np.isfinite(r[f"{name}_release_s"]):
            return ["not run"] * (2 if name == "nominal" else 3)
        c = [f"{r[f'{name}_release_s']:.4f}"]
        if name == "proposed" and np.isfinite(r["proposed_predicted_sd_m"]):
            c.append(f"{_fmt(r[f'{name}_predicted_m'])} (sd {r['proposed_predicted_sd_m']:.3f})")
        elif name != "nominal":
            c.append(_fmt(r[f"{name}_predicted_m"]))
        return c + [_fmt(r[f"{name}_measured_m"])]

    for r in t:
        out.append("| " + " | ".join([str(r["no"])] + sum((cells(r, n) for n in SERIES), [])) + " |")
    mean = ["mean ± std"]
    for name in SERIES:
        mean.append(f"{mean_std([r[f'{name}_release_s'] for r in t])[0]:.4f}")
        if name != "nominal":
            mean.append(_ms([r[f"{name}_predicted_m"] for r in t]))
        mean.append(_ms([r[f"{name}_measured_m"] for r in t]))
    out.append("| " + " | ".join(mean) + " |")
    p = PAPER_TABLE1
    pm = {k: mean_std(p[k]) for k in ("nominal", "proposed_predicted", "proposed_measured")}
    paper = ["paper", f"{p['nominal_release']:.3f}", f"{pm['nominal'][0]:+.2f} ± {pm['nominal'][1]:.2f}",
             f"{p['proposed_release']:.3f}", f"{pm['proposed_predicted'][0]:+.2f} ± {pm['proposed_predicted'][1]:.2f}",
             f"{pm['proposed_measured'][0]:+.2f} ± {pm['proposed_measured'][1]:.2f}", "", "", ""]
    out.append("| " + " | ".join(paper) + " |")
    return "\n".join(out) + "\n"


def table1_csv(rows, n_throws: int) -> str:
    t = table1_rows(rows, n_throws)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(t[0]) if t else ["no"], lineterminator="\n")
    w.writeheader()
    w.writerows(t)
    return buf.getvalue()


def series_stats(rows) -> dict:
    """The counts and figures of one controller's throws, so that none can be misread: `throws`
    (rows), `completed` (ran: not refused), `refused` (the controller or the plant refused to start
    it), `saturated` (completed throws with at least one saturated sample), `hits` (reached the
    plane of the mark); the signed error's mean and sample std, mean |e|, the release time's mean
    and std, the predicted error's mean and the mean |predicted - measured| over the hits."""
    done = [r for r in rows if r["flight_status"] != "refused"]
    hits = [r for r in done if r["flight_status"] == "hit"]
    e = [r["target_error_m"] for r in hits]
    m, sd = mean_std(e)
    rel_m, rel_sd = mean_std([r["release_s"] for r in done])
    sds = [r for r in hits if np.isfinite(r.get("predicted_sd_m", math.nan)) and r["predicted_sd_m"] > 0]
    return {"throws": len(rows), "completed": len(done), "refused": len(rows) - len(done),
            "saturated": sum(1 for r in done if r.get("saturated_samples", 0) > 0), "hits": len(hits),
            "contradicted": sum(1 for r in hits if r.get("landing_contradicted")),
            "mean_m": m, "std_m": sd, "mean_abs_m": mean_std([abs(v) for v in e])[0],
            "release_mean_s": rel_m, "release_std_s": rel_sd,
            "predicted_mean_m": mean_std([r["predicted_error_m"] for r in hits])[0],
            "mean_abs_gap_m": mean_std([abs(r["predicted_error_m"] - r["target_error_m"]) for r in hits])[0],
            "predicted_sd_mean_m": mean_std([r["predicted_sd_m"] for r in sds])[0],
            "within_2sd": float(np.mean([abs(r["target_error_m"] - r["predicted_error_m"]) <= 2.0 * r["predicted_sd_m"]
                                         for r in sds])) if sds else math.nan,
            "landing_bias_last_m": float(max(done, key=lambda r: r.get("throw", 0)).get("landing_bias_m", math.nan))
            if done else math.nan}


COUNTS = ("throws", "completed", "refused", "saturated", "hits", "contradicted")
FIGURES = ("mean_m", "std_m", "mean_abs_m", "release_mean_s", "predicted_mean_m", "mean_abs_gap_m",
           "predicted_sd_mean_m", "within_2sd", "landing_bias_last_m")


def seeds_of(rows) -> list[int]:
    """The seeds of an experiment's rows, in the order of their points."""
    return [seed for _, seed in sorted({(r["point"], r["seed"]) for r in rows})]


def over_seeds(per_seed: list[dict], names=SERIES) -> dict:
    """Per controller: the counts summed over the seeds and, of each figure of series_stats, the
    mean over the seeds and its spread across them (sample std; NaN figures left out)."""
    out = {}
    for name in names:
        stats = [p[name] for p in per_seed if name in p]
        o = {"seeds": len(stats), **{k: sum(st[k] for st in stats) for k in COUNTS},
             "seeds_with_refused": sum(1 for st in stats if st["refused"]),
             "seeds_with_saturated": sum(1 for st in stats if st["saturated"])}
        for k in FIGURES:
            m, sd = mean_std([st[k] for st in stats])
            o[k], o[f"{k}_across_seeds_sd"] = m, sd
        out[name] = o
    return out


def summary(rows, scenario_source: str, n_throws: int, names=SERIES) -> dict:
    """summary.json: per controller the counts and figures of its throws (series_stats), per seed
    the same, over the seeds their mean and spread (over_seeds), and every throw's row.
    Deterministic (a function of the rows only), so an interrupted and resumed run gives the
    same bytes as an uninterrupted one."""
    seeds = seeds_of(rows)
    per_seed = []
    for seed in seeds:
        mine = [r for r in rows if r["seed"] == seed]
        per_seed.append({"seed": seed, **{n: series_stats([r for r in mine if r["controller"] == n]) for n in names}})
    s = {"settings": "settings.toml", "n_throws": n_throws, "seeds": seeds,
         "controllers": {n: series_stats([r for r in rows if r["controller"] == n]) for n in names},
         "per_seed": per_seed, "over_seeds": over_seeds(per_seed, names), "throws": []}
    for r in rows:
        s["throws"].append({k: v for k, v in r.items() if k != "point"})
    return s


OVER_SEEDS_FIELDS = ("controller", "seeds", *COUNTS, "seeds_with_refused", "seeds_with_saturated",
                     *(f for k in FIGURES for f in (k, f"{k}_across_seeds_sd")))
PER_SEED_FIELDS = ("seed", "controller", *COUNTS, *FIGURES)


def _csv(fields, rows) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in fields})
    return buf.getvalue()


def over_seeds_csv(summ: dict, names=SERIES) -> str:
    """over_seeds.csv: one row per controller (over_seeds)."""
    return _csv(OVER_SEEDS_FIELDS, [{"controller": n, **summ["over_seeds"][n]} for n in names])


def per_seed_csv(summ: dict, names=SERIES) -> str:
    """seeds.csv: one row per seed and controller (series_stats)."""
    return _csv(PER_SEED_FIELDS, [{"seed": p["seed"], "controller": n, **p[n]} for p in summ["per_seed"] for n in names])


def _pm(m, sd, digits=3, sign=True) -> str:
    if not math.isfinite(m):
        return "n/a"
    head = f"{m:+.{digits}f}" if sign else f"{m:.{digits}f}"
    return head + (f" ± {sd:.{digits}f}" if math.isfinite(sd) else "")


def over_seeds_markdown(summ: dict, names=SERIES) -> str:
    """The table over seeds: per controller the throws completed, refused and saturated (summed),
    and the mean over the seeds ± the spread across them of the mean e, the std of e, mean |e|,
    the release time and mean |predicted - measured|."""
    head = ["controller", "seeds", "completed / throws", "refused", "saturated", "mean e (m)", "std e (m)",
            "mean abs(e) (m)", "release (s)", "abs(pred - meas) (m)", "predicted sd (m)", "within 2 sd"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in names:
        o = summ["over_seeds"][n]
        f = lambda k, **kw: _pm(o[k], o[f"{k}_across_seeds_sd"], **kw)  # noqa: E731
        out.append("| " + " | ".join([LABELS.get(n, n), str(o["seeds"]), f"{o['completed']} / {o['throws']}",
                                       str(o["refused"]), str(o["saturated"]), f("mean_m"), f("std_m", sign=False),
                                       f("mean_abs_m", sign=False), f("release_mean_s", digits=4, sign=False),
                                       f("mean_abs_gap_m", sign=False), f("predicted_sd_mean_m", sign=False),
                                       f("within_2sd", digits=2, sign=False)]) + " |")
    return "\n".join(out) + "\n"


def fig9_key(rows):
    """The proposed throw that Fig. 9 shows: the first whose release time was modified (as in the
    paper's figure), else the first one."""
    pro = [r for r in rows if r["controller"] == "proposed"]
    for r in pro:
        if abs(r["release_s"] - r["planned_release_s"]) > 1e-9:
            return r
    return pro[0] if pro else None


WITHIN_M = 0.05          # "share within 5 cm"
SUMMARY_FIELDS = ("point", "controller", "throws", "hits", "refused", "mean_m", "std_m", "mean_abs_m",
                  "share_within_5cm", "predicted_sd_mean_m", "within_2sd", "landing_bias_last_m")


def _point_stats(e: np.ndarray, refused: int, sd=None, predicted=None, bias=None, done=None) -> dict:
    """The summary figures of one point and controller from its errors in throw order: the mean,
    the sample std (ddof = 1) and mean |e| of the finite ones, the share of all within 5 cm.
    Computed with numpy's own reductions in the order ndarray.mean and ndarray.std take (a sum,
    a division; the deviations squared, their sum, a division, a square root), so the figures are
    those of ok.mean(), ok.std(ddof=1), np.abs(ok).mean() bit for bit, at a fraction of their
    cost for the many small arrays of a large campaign (tests/cosim/test_store_layout.py).
    The trust (series_stats' definitions): over the hits with a positive predicted sd `sd`, its
    mean and the share whose |e - predicted| is within 2 sd; the landing bias `bias` of the last
    throw that ran (`done`: not refused). Without these arrays the three are NaN."""
    n = len(e)
    ok = e[np.isfinite(e)]
    k = len(ok)
    if k:
        a = np.abs(ok)
        mean = np.add.reduce(ok) / k
        d = ok - mean
        std = float(np.sqrt(np.add.reduce(d * d) / (k - 1))) if k > 1 else 0.0
        mean_abs = float(np.add.reduce(a) / k)
        within = int(np.count_nonzero(a <= WITHIN_M))
        mean = float(mean)
    else:
        mean = std = mean_abs = math.nan
        within = 0
    sd_mean = within_2sd = bias_last = math.nan
    if sd is not None and predicted is not None:
        use = np.isfinite(e) & np.isfinite(sd) & (sd > 0)
        if use.any():
            sd_mean = float(np.mean(sd[use]))
            within_2sd = float(np.mean(np.abs(e[use] - predicted[use]) <= 2.0 * sd[use]))
    if bias is not None and done is not None and done.any():
        bias_last = float(bias[done][-1])
    return {"throws": n, "hits": k, "refused": refused, "mean_m": mean, "std_m": std, "mean_abs_m": mean_abs,
            "share_within_5cm": within / n if n else math.nan, "predicted_sd_mean_m": sd_mean,
            "within_2sd": within_2sd, "landing_bias_last_m": bias_last}


POINT_STATS = ("throws", "hits", "refused", "mean_m", "std_m", "mean_abs_m", "share_within_5cm",
               "predicted_sd_mean_m", "within_2sd", "landing_bias_last_m")


def _column(rows, key: str) -> np.ndarray:
    return np.array([r.get(key, math.nan) for r in rows], dtype=float)


def _summary_list(stats: dict, spec: CampaignSpec) -> list[dict]:
    """stats: (point, controller) -> _point_stats as a dict or as a tuple in POINT_STATS order."""
    empty = _point_stats(np.zeros(0), 0)
    out = []
    for i, values in enumerate(spec.points):
        for c in spec.controllers:
            st = stats.get((i, c), empty)
            out.append({"point": i, "controller": c, **values,
                        **(st if isinstance(st, dict) else dict(zip(POINT_STATS, st)))})
    return out


def summarise(rows, spec: CampaignSpec) -> list[dict]:
    """Per point and controller: mean and sample std of the signed error, mean |e|, the share of
    throws within 5 cm (a throw that misses the plane or is refused counts as outside), and the
    trust: the mean e_y_pred_sd, the share of hits within 2 of it of their prediction and the
    landing bias learnt by the last throw. `rows`: a list of rows (in throw order within a point);
    CampaignDigest gives the same from the streamed tables of a run folder."""
    by = {}
    for r in rows:
        by.setdefault((r["point"], r["controller"]), []).append(r)
    stats = {}
    for k, rs in by.items():
        done = np.array([r["flight_status"] != "refused" for r in rs], dtype=bool)
        stats[k] = _point_stats(_column(rs, "target_error_m"), int((~done).sum()), _column(rs, "predicted_sd_m"),
                                _column(rs, "predicted_error_m"), _column(rs, "landing_bias_m"), done)
    return _summary_list(stats, spec)


class SummaryView(Sequence):
    """summarise's list for a campaign digest, made one dict at a time as it is read (the figures
    are kept as numbers: a campaign of 10^5 points does not hold 10^5 dicts)."""

    def __init__(self, stats: np.ndarray, have: np.ndarray, spec: CampaignSpec):
        self._stats, self._have, self._spec = stats, have, spec
        self._empty = _point_stats(np.zeros(0), 0)

    def __len__(self) -> int:
        return len(self._spec.points) * len(self._spec.controllers)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(k)
        i, j = divmod(k, len(self._spec.controllers))
        if self._have[i, j]:
            v = self._stats[i, j]
            st = dict(zip(POINT_STATS, (int(v[0]), int(v[1]), int(v[2]), *(float(x) for x in v[3:]))))
        else:
            st = self._empty
        return {"point": i, "controller": self._spec.controllers[j], **self._spec.points[i], **st}


class CampaignDigest:
    """What a campaign's reports take from its rows, gathered from the sorted tables of whole
    points a run folder streams (RunFolder.tables), one at a time, so no report needs all the rows
    in memory: the number of rows, the summary per point and controller (summarise's figures,
    bit for bit, kept as numbers), the first `keep` rows' point, controller and error (the errors
    figure) and, with traces, the first `keep_traces` throws whose trace exists (the report's
    links)."""

    def __init__(self, spec: CampaignSpec, keep: int = 50_000, trace_of=None, keep_traces: int = 1000):
        self.spec, self.keep, self.trace_of, self.keep_traces = spec, keep, trace_of, keep_traces
        self.count = 0
        self.shown: list[dict] = []
        self.traces: list = []        # (stem, controller, path) of the first keep_traces traces
        shape = (len(spec.points), len(spec.controllers))
        self._stats = np.zeros(shape + (len(POINT_STATS),))
        self._have = np.zeros(shape, dtype=bool)
        self._column = {c: j for j, c in enumerate(spec.controllers)}
        # per controller: hits, with a positive sd, sum of sd, within 2 sd, contradicted, sum |gap|
        self._trust = np.zeros((len(spec.controllers), 6))

    def add(self, table) -> None:
        n = table.num_rows
        if not n:
            return
        points = np.asarray(table.column("point").to_numpy(zero_copy_only=False), dtype=np.int64)
        ctl = table.column("controller").to_pylist()
        e = self._floats(table, "target_error_m")
        sd, predicted, bias = (self._floats(table, k) for k in ("predicted_sd_m", "predicted_error_m", "landing_bias_m"))
        refused = np.array([s == "refused" for s in table.column("flight_status").to_pylist()], dtype=bool)
        names: dict = {}
        codes = np.array([names.setdefault(c, len(names)) for c in ctl], dtype=np.int64)
        starts = np.flatnonzero(np.concatenate([[True], (np.diff(points) != 0) | (np.diff(codes) != 0)]))
        for a, b in zip(starts.tolist(), np.append(starts[1:], n).tolist()):
            i, j = int(points[a]), self._column.get(ctl[a])
            if j is None or not 0 <= i < len(self.spec.points):
                continue                  # a row of no point or controller of this campaign
            self._stats[i, j] = tuple(_point_stats(e[a:b], int(refused[a:b].sum()), sd[a:b], predicted[a:b],
                                                   bias[a:b], ~refused[a:b]).values())
            self._have[i, j] = True
        contradicted = self._floats(table, "landing_contradicted")
        hit = np.isfinite(e)
        use = hit & np.isfinite(sd) & (sd > 0)
        for c, j in self._column.items():
            mine = codes == names[c] if c in names else None
            if mine is None:
                continue
            h, u = mine & hit, mine & use
            self._trust[j] += (np.count_nonzero(h), np.count_nonzero(u), sd[u].sum(),
                               np.count_nonzero(np.abs(e[u] - predicted[u]) <= 2.0 * sd[u]),
                               np.count_nonzero(np.nan_to_num(contradicted[h]) > 0), np.abs(predicted[h] - e[h]).sum())
        room = self.keep - len(self.shown)
        if room > 0:
            self.shown += [{"point": int(p), "controller": c, "target_error_m": float(x)}
                           for p, c, x in zip(points[:room], ctl[:room], e[:room])]
        if self.trace_of is not None and len(self.traces) < self.keep_traces:
            throws = table.column("throw").to_pylist()
            for p, c, t in zip(points.tolist(), ctl, throws):
                path = self.trace_of(p, c, t)
                if path.is_file():
                    self.traces.append((path.stem, c, path))
                    if len(self.traces) >= self.keep_traces:
                        break
        self.count += n

    def trust(self) -> dict:
        """Per controller, over all the campaign's hits, series_stats' trust figures: hits, the
        mean predicted sd, the share within 2 sd of the prediction, the contradicted landings and
        mean |predicted - measured| (the landing bias at the end is per point: summary.csv)."""
        out = {}
        for c, j in self._column.items():
            hits, n_sd, sum_sd, within, contra, gap = self._trust[j]
            out[c] = {"hits": int(hits), "predicted_sd_mean_m": sum_sd / n_sd if n_sd else math.nan,
                      "within_2sd": within / n_sd if n_sd else math.nan, "contradicted": int(contra),
                      "mean_abs_gap_m": gap / hits if hits else math.nan, "landing_bias_last_m": math.nan}
        return out

    @staticmethod
    def _floats(table, key: str) -> np.ndarray:
        """A table's column as floats (NaN where the rows have none)."""
        if key not in table.column_names:
            return np.full(table.num_rows, math.nan)
        return np.asarray(table.column(key).to_numpy(zero_copy_only=False), dtype=float)

    def summary(self) -> SummaryView:
        return SummaryView(self._stats, self._have, self.spec)


def summary_csv(summary: list[dict], spec: CampaignSpec) -> str:
    buf = io.StringIO()
    fields = ["point", "controller", *spec.keys, *SUMMARY_FIELDS[2:]]
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for s in summary:
        w.writerow({k: s.get(k) for k in fields})
    return buf.getvalue()
