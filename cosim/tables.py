"""The tables a run folder gets from its rows, as pure functions of the rows (so a resumed run
writes the same bytes as an uninterrupted one): the experiment's Table 1 beside the paper's
published numbers and its summary; a campaign's summary per point and controller."""
from __future__ import annotations

import csv
import io
import math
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


def summarise(rows, spec: CampaignSpec) -> list[dict]:
    """Per point and controller: mean and sample std of the signed error, mean |e|, the share of
    throws within 5 cm (a throw that misses the plane or is refused counts as outside), and the
    trust: the mean e_y_pred_sd, the share of hits within 2 of it of their prediction and the
    landing bias learnt by the last throw (series_stats)."""
    by = {}
    for r in rows:
        by.setdefault((r["point"], r["controller"]), []).append(r)
    out = []
    for i, values in enumerate(spec.points):
        for c in spec.controllers:
            rs = by.get((i, c), [])
            e = np.array([r["target_error_m"] for r in rs], dtype=float)
            ok = e[np.isfinite(e)]
            st = series_stats(rs)
            out.append({"point": i, "controller": c, **values, "throws": len(rs),
                        "hits": int(np.isfinite(e).sum()),
                        "refused": sum(1 for r in rs if r["flight_status"] == "refused"),
                        "mean_m": float(ok.mean()) if len(ok) else math.nan,
                        "std_m": float(ok.std(ddof=1)) if len(ok) > 1 else (0.0 if len(ok) else math.nan),
                        "mean_abs_m": float(np.abs(ok).mean()) if len(ok) else math.nan,
                        "share_within_5cm": float(np.mean(np.abs(np.nan_to_num(e, nan=np.inf)) <= WITHIN_M))
                        if len(rs) else math.nan,
                        **{k: st[k] for k in ("predicted_sd_mean_m", "within_2sd", "landing_bias_last_m")}})
    return out


def summary_csv(summary: list[dict], spec: CampaignSpec) -> str:
    buf = io.StringIO()
    fields = ["point", "controller", *spec.keys, *SUMMARY_FIELDS[2:]]
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for s in summary:
        w.writerow({k: s.get(k) for k in fields})
    return buf.getvalue()
