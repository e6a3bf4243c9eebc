"""Controller presets: the FMU parameters that make each controller, on top of the scenario.

    nominal    the nominal compensator (mode 0, Eq. 3 + 5): the paper's baseline
    adaptive   the adaptive compensator without the release-time modification (mode 1)
    paper      the paper's proposed controller exactly as published: Eq. 11-14 and the
               predictor of Eq. 20-21 (adapt_robust off, release at samples, no latency, the
               motor encoders)
    proposed   ours: the FMU's defaults, the paper's method with every extension that is on by
               default (controller_fmu_src/README.md)
"""
from __future__ import annotations

# the series of the paper experiment (Table 1), in the order they are reported, and their labels
SERIES = ("nominal", "paper", "proposed")
LABELS = {"nominal": "Nominal", "paper": "Paper's proposed", "proposed": "Proposed (ours)"}

# a controller preset: the FMU parameters that make the controller (on top of the scenario).
# "paper" is the paper's proposed controller exactly (adapt_robust off: Eq. 11-14 and the
# predictor as published; release_latency keeps its default 0); "proposed" is ours, the FMU's
# defaults with every extension that is on by default.
PRESETS = {
    "nominal": {"mode": 0},
    "adaptive": {"mode": 1},
    "paper": {"mode": 2, "adapt_robust": False, "release_subsample": 0, "release_latency": 0.0,
              "link_state_source": 0},
    "proposed": {"mode": 2},
}
