"""Controller presets: the FMU parameters that make each controller, on top of the scenario.

    nominal    the nominal compensator (mode 0, Eq. 3 + 5): the paper's baseline (no landing
               feedback: its prediction open loop, as the paper's)
    adaptive   the adaptive compensator without the release-time modification (mode 1)
    paper      the paper's proposed controller as published: Eq. 11-14 and the predictor of
               Eq. 20-21 (adapt_robust off, release at samples, no latency, the motor
               encoders, no landing feedback), its forward search for the release (release_rule
               1, docs/design.md section 4.1), at adaptation gains chosen by a stated rule
               (PAPER_GAIN_SCALE)
    proposed   ours: the FMU's defaults, the paper's method with every extension that is on by
               default (controller_fmu_src/README.md), the landing feedback among them
"""
from __future__ import annotations

# the series of the paper experiment (Table 1), in the order they are reported, and their labels
SERIES = ("nominal", "paper", "proposed")
LABELS = {"nominal": "Nominal", "paper": "Paper's proposed", "proposed": "Proposed (ours)"}

# The paper gives no adaptation gains (Gamma, lambda), so the paper's law runs at gains chosen by
# a rule (docs/design.md section 3.1): the largest common scale s* of the FMU's default Gammas at
# which the paper's law completes every throw of seeds 1-16 of the paper experiment without a
# saturated sample (s* = 0.958, studies/gamma_sensitivity.py), divided by a margin of 4; s*/4 is
# also half the scale (0.477) at which the sampled loop, linearised along a throw with the belt,
# becomes unstable. lambda_pen keeps its 1000 (the penalty's stability bound is far).
PAPER_GAIN_SCALE = 0.24
DEFAULT_GAMMAS = {"M12": 1e-4, "M11": 1e-4, "M22": 1e-4, "Mg1": 1e-2, "Mg2": 1e-2, "D1": 1e-3, "D2": 1e-3,
                  "F1": 1e-3, "F2": 1e-3}      # the FMU's start values (controller_fmu_src/variables.py)
PAPER_GAMMAS = {f"gamma{j}_{p}": DEFAULT_GAMMAS[p] * PAPER_GAIN_SCALE
                for j, params in ((1, ("M12", "M11", "Mg1", "D1", "F1")), (2, ("M12", "M22", "Mg2", "D2", "F2")))
                for p in params}

# a controller preset: the FMU parameters that make the controller (on top of the scenario).
# "paper" is the paper's proposed controller (adapt_robust off: Eq. 11-14 and the predictor as
# published; release_latency 0; the release at the first sample of the window whose predicted
# |e_y| stops falling; no landing feedback: the prediction open loop) at the gains of the rule
# above; "nominal" has no landing feedback either (the paper's baseline); "proposed" is ours, the
# FMU's defaults with every extension that is on by default, the landing feedback among them (the
# same rule does not improve its gains: mean |e| 5.2 mm at scale 0.24, 0.5, 1 and 2 over seeds
# 1-16, measured before the landing feedback).
PRESETS = {
    "nominal": {"mode": 0, "landing_feedback": 0, "belt_identify": 0, "rate_estimate": 0},
    "adaptive": {"mode": 1},
    "paper": {"mode": 2, "adapt_robust": False, "release_subsample": 0, "release_latency": 0.0,
              "link_state_source": 0, "release_rule": 1, "landing_feedback": 0, "belt_identify": 0,
              "rate_estimate": 0,
              **PAPER_GAMMAS},
    "proposed": {"mode": 2},
}
