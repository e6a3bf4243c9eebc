"""examples/paper_robot.toml: the simulated robot as noisy as the paper's, fitted to the paper's
NOMINAL row only (mean -0.29 m, std 0.09 m over ten throws; fitted on seeds 1-4 pooled, 40 throws).
Its nominal row lands in the fit's goal, and the paper's law at its rule gains completes every throw
of seeds 1-8 under it without a saturated sample; what the controllers give there is a prediction,
reported in docs/results.md, not asserted beyond that."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cosim

PROFILE = Path(__file__).resolve().parents[2] / "examples" / "paper_robot.toml"


@pytest.fixture(scope="module")
def profile_run(fmu_file, tmp_path_factory):
    return cosim.run_experiment(PROFILE, out=tmp_path_factory.mktemp("paper_robot") / "run", seeds="1-8",
                                fmu=fmu_file, progress=False)


def test_the_nominal_row_over_seeds_1_to_4_is_the_papers(profile_run):
    """The fit's goal: mean within -0.29 +- 0.03 m, std within 0.09 +- 0.03 m (the 40 nominal throws
    of seeds 1-4 pooled; measured -0.290 / 0.090 m)."""
    e = np.array([r["target_error_m"] for r in profile_run.rows if r["controller"] == "nominal"
                  and r["seed"] in (1, 2, 3, 4)])
    assert len(e) == 40 and np.all(np.isfinite(e))
    assert abs(e.mean() + 0.29) <= 0.03 and abs(e.std(ddof=1) - 0.09) <= 0.03


def test_the_papers_law_completes_every_throw_under_the_profile(profile_run):
    over = profile_run.summary["over_seeds"]
    for name in ("paper", "proposed"):
        assert (over[name]["completed"], over[name]["refused"], over[name]["saturated"]) == (80, 0, 0), name
    assert over["paper"]["release_mean_s"] < 0.318, "the paper's forward search releases early here too"


def test_the_profile_differs_from_the_paper_scenario_in_the_two_fitted_values_only():
    """Everything else the file writes is a default of its component (stated for the record): the
    fit moved the nominal model's scale and the release kick's sd, nothing else."""
    from cosim.scenario import load_scenario
    mine, paper = load_scenario(PROFILE).tables(), load_scenario().tables()
    changed = {f"{t}.{k}" for t in mine for k in mine[t] if k != "out" and mine[t][k] != paper[t].get(k)}
    assert changed == {"nominal_model.scale", "disturbance.release_kick_sd_m_per_s"}, changed
