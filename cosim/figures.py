"""Fig. 9 of the paper from a co-simulated throw of the proposed controller."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cosim.master import ESTIMATES  # noqa: E402


def fig9(record, path: str | Path):
    """(a) reference (dotted) and measured (solid) angles with the planned (dotted) and actual
    (solid) release times; (b) the estimates normalised by their initial values; (c) the modified
    release time t_R against time, the actual release marked."""
    r = record.result
    t = r.column("time")
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 10), constrained_layout=True)
    a = ax[0]
    for j, color in ((1, "C0"), (2, "C1")):
        a.plot(t, r.column(f"qd{j}"), ":", color=color, label=f"reference $\\theta_{{d{j}}}$")
        a.plot(t, r.column(f"theta{j}_m"), "-", color=color, label=f"measured $\\theta_{j}$ (motor encoder)")
    a.axvline(r.planned_release_time, ls=":", color="k", label=f"planned release {r.planned_release_time:.3f} s")
    a.axvline(r.release_time, ls="-", color="k", label=f"actual release {r.release_time:.3f} s")
    a.set(xlabel="time (s)", ylabel="angle (rad)", title=f"(a) arm angles, proposed controller, throw {record.index}")
    a.legend(fontsize=8, loc="best")

    b = ax[1]
    for name in ESTIMATES:
        col = r.column(name)
        init = record.params.get(f"{name}_0", col[0])
        b.plot(t, col / init if init else col, label=name)
    b.axvline(r.release_time, ls="-", color="k", lw=0.8)
    b.set(xlabel="time (s)", ylabel="estimate / initial value", title="(b) estimated parameters, normalised")
    b.legend(fontsize=7, ncol=2, loc="best")

    c = ax[2]
    # t_R from the opening of the modification window until the release
    n_before = record.params.get("n_mod_before", 4)
    window = (t >= r.planned_release_time - n_before * (t[1] - t[0]) - 1e-9) & (t <= r.release_time + 1e-9)
    c.step(t[window], r.column("t_R")[window], where="post", marker=".", label="release time $t_R$")
    c.plot([r.release_time], [r.release_time], "ko", label="actual release")
    c.axhline(r.planned_release_time, ls=":", color="k", label="planned release time")
    lo = r.planned_release_time - 0.06
    c.set(xlim=(lo, r.planned_release_time + 0.06), xlabel="time (s)", ylabel="$t_R$ (s)",
          title="(c) modified release time")
    c.legend(fontsize=8, loc="best")
    fig.savefig(path, dpi=120)
    plt.close(fig)
