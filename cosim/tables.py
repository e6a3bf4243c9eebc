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


def table1_rows(rows, n_throws: int) -> list[dict]:
    """One row per throw number; a throw that was not run (an interrupted experiment) is NaN."""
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
        if name != "nominal":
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


def summary(rows, scenario_source: str, n_throws: int) -> dict:
    """Deterministic (a function of the rows only), so an interrupted and resumed run gives the
    same bytes as an uninterrupted one."""
    s = {"settings": "settings.toml", "n_throws": n_throws, "throws": []}
    for r in rows:
        s["throws"].append({k: v for k, v in r.items() if k not in ("point", "seed")})
    for name in SERIES:
        m, sd = mean_std([r["target_error_m"] for r in rows if r["controller"] == name])
        a = [abs(r["target_error_m"]) for r in rows if r["controller"] == name]
        s[f"{name}_mean_m"], s[f"{name}_std_m"] = m, sd
        s[f"{name}_mean_abs_m"] = mean_std(a)[0]
        s[f"{name}_done"] = len(a)
    return s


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
                  "share_within_5cm")


def summarise(rows, spec: CampaignSpec) -> list[dict]:
    """Per point and controller: mean and sample std of the signed error, mean |e|, the share of
    throws within 5 cm (a throw that misses the plane or is refused counts as outside)."""
    by = {}
    for r in rows:
        by.setdefault((r["point"], r["controller"]), []).append(r)
    out = []
    for i, values in enumerate(spec.points):
        for c in spec.controllers:
            rs = by.get((i, c), [])
            e = np.array([r["target_error_m"] for r in rs], dtype=float)
            ok = e[np.isfinite(e)]
            out.append({"point": i, "controller": c, **values, "throws": len(rs),
                        "hits": int(np.isfinite(e).sum()),
                        "refused": sum(1 for r in rs if r["flight_status"] == "refused"),
                        "mean_m": float(ok.mean()) if len(ok) else math.nan,
                        "std_m": float(ok.std(ddof=1)) if len(ok) > 1 else (0.0 if len(ok) else math.nan),
                        "mean_abs_m": float(np.abs(ok).mean()) if len(ok) else math.nan,
                        "share_within_5cm": float(np.mean(np.abs(np.nan_to_num(e, nan=np.inf)) <= WITHIN_M))
                        if len(rs) else math.nan})
    return out


def summary_csv(summary: list[dict], spec: CampaignSpec) -> str:
    buf = io.StringIO()
    fields = ["point", "controller", *spec.keys, *SUMMARY_FIELDS[2:]]
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for s in summary:
        w.writerow({k: s.get(k) for k in fields})
    return buf.getvalue()
