"""The paper scenario's defaults as the planner and the design maps need them, read from
cosim/data/paper.toml, the one place they are written."""
from __future__ import annotations

import functools
import tomllib

from cosim.scenario import PAPER_TOML


@functools.lru_cache(maxsize=1)
def tables() -> dict:
    with open(PAPER_TOML, "rb") as f:
        return tomllib.load(f)


def design_defaults() -> dict:
    """Mark, arm, gravity, start pose, sample period, release point and timing of the paper scenario
    (planner keyword names)."""
    s, c = tables()["scenario"], tables()["controller"]
    return {"x_e": s["mark_x_m"], "y_e": s["mark_y_m"], "l1": s["link1_length_m"], "l2": s["link2_length_m"],
            "g": s["gravity_m_per_s2"], "theta0": (s["theta1_0_rad"], s["theta2_0_rad"]),
            "Ts": s["sample_period_s"], "x_r": c["x_r"], "y_r": c["y_r"], "t_t": c["t_t"], "t_c": c["t_c"]}


@functools.lru_cache(maxsize=1)
def nominal_phi() -> tuple:
    """The paper scenario's nominal rigid model in the planner's order
    a = [M12 M11 Mg1 D1 F1 M22 Mg2 D2 F2] (the nominal compensator's parameters)."""
    from cosim.scenario import load_scenario
    e = load_scenario().nominal_estimates()
    return tuple(float(e[k]) for k in ("phi1_M12_0", "phi1_M11_0", "phi1_Mg1_0", "phi1_D1_0", "phi1_F1_0",
                                       "phi2_M22_0", "phi2_Mg2_0", "phi2_D2_0", "phi2_F2_0"))


@functools.lru_cache(maxsize=1)
def controller_defaults() -> dict:
    """The controller FMU's parameter start values by name, from its variable table
    (controller_fmu_src/variables.py, which takes the paper scenario's from paper.toml)."""
    from controller_fmu_src.variables import load
    return {v.name: v.start for v in load() if v.causality == "parameter"}
