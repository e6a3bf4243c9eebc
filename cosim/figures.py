"""Fig. 9 of the paper from a co-simulated throw of the proposed controller."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cosim.master import ESTIMATES  # noqa: E402


def fig9(trace, row: dict, params: dict | None, path: str | Path):
    """(a) reference (dotted) and measured (solid) angles with the planned (dotted) and actual
    (solid) release times; (b) the estimates normalised by their initial values; (c) the modified
    release time t_R against time, the actual release marked. `trace`: a ThrowResult (or the
    trace read back with cosim.master.read_trace); `row`: the throw's row (release times, index)."""
    r = trace
    planned, released = row["planned_release_s"], row["release_s"]
    params = params or {}
    t = r.column("time")
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 10), constrained_layout=True)
    a = ax[0]
    for j, color in ((1, "C0"), (2, "C1")):
        a.plot(t, r.column(f"qd{j}"), ":", color=color, label=f"reference $\\theta_{{d{j}}}$")
        a.plot(t, r.column(f"theta{j}_m"), "-", color=color, label=f"measured $\\theta_{j}$ (motor encoder)")
    a.axvline(planned, ls=":", color="k", label=f"planned release {planned:.3f} s")
    a.axvline(released, ls="-", color="k", label=f"actual release {released:.4f} s")
    a.set(xlabel="time (s)", ylabel="angle (rad)", title=f"(a) arm angles, proposed controller, throw {row['throw'] + 1}")
    a.legend(fontsize=8, loc="best")

    b = ax[1]
    for name in ESTIMATES:
        col = r.column(name)
        init = col[0]
        b.plot(t, col / init if init else col, label=name)
    b.axvline(released, ls="-", color="k", lw=0.8)
    b.set(xlabel="time (s)", ylabel="estimate / initial value", title="(b) estimated parameters, normalised")
    b.legend(fontsize=7, ncol=2, loc="best")

    c = ax[2]
    # t_R from the opening of the modification window until the release
    n_before = params.get("n_mod_before", 4)
    window = (t >= planned - n_before * (t[1] - t[0]) - 1e-9) & (t <= released + 1e-9)
    c.step(t[window], r.column("t_R")[window], where="post", marker=".", label="release time $t_R$")
    c.plot([released], [released], "ko", label="actual release")
    c.axhline(planned, ls=":", color="k", label="planned release time")
    lo = planned - 0.06
    c.set(xlim=(lo, planned + 0.06), xlabel="time (s)", ylabel="$t_R$ (s)",
          title="(c) modified release time")
    c.legend(fontsize=8, loc="best")
    fig.savefig(path, dpi=120)
    plt.close(fig)
