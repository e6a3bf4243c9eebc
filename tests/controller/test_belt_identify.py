"""The belt identified in the throw (belt_identify, docs/design.md section 6.6) on stepped traces:
the bank's choice is, sample by sample, the softest-minimum rule applied to the innovations of
single observers with each candidate belt; on belts the controller was not told of it finds the
belt and the hit; where it does not apply it changes nothing; bad ranges are refused naming the
parameter."""
import math

import numpy as np
import pytest
from fmpy import read_model_description

from cosim import master
from cosim.controller_fmu import ControllerError
from cosim.scenario import load_scenario
from cosim.controller_fmu import ControllerFMU, INPUTS
from cosim.presets import PRESETS
from cosim.tasks import make_plant

GRID = 40.0 * 100.0 ** (np.arange(21) / 20.0)      # the default candidates, 40 to 4000 N m/rad
SKIP, WAIT, MIN_RATIO, HYSTERESIS = 10, 20, 1.25, 0.1    # belt_bank.h
ALPHA = 0.1                                         # OBS_INNOVATION_ALPHA, observer.h


def _throw(fmu_file, plant: dict, controller: dict | None = None, throw_index=0):
    """A proposed throw with the belt identified (belt_identify = 1 unless `controller` says)."""
    scenario = load_scenario(overrides={"plant": plant})
    params = scenario.controller_parameters({**PRESETS["proposed"], "belt_identify": 1,
                                             **(controller or {})})
    with ControllerFMU(fmu_file) as ctl:
        r = master.run_throw(ctl, make_plant(scenario, scenario.experiment.seed, throw_index), params)
    return r, params


def _softest_minimum(sums, active):
    minima = [i for i in range(1, len(sums) - 1) if sums[i] <= sums[i - 1] and sums[i] < sums[i + 1]]
    if not minima:
        return active
    best = min(sums[i] for i in minima)
    return next(i for i in minima if sums[i] <= MIN_RATIO * best)


def test_the_bank_chooses_what_single_observers_of_each_candidate_say(fmu_file):
    """An 80 N m/rad belt (the controller's belt_stiffness stays 400): the throw with the bank is
    replayed, up to its release, into the FMU once per candidate with belt_identify = 0 and
    belt_stiffness = that candidate (before the release the torques do not depend on the
    observer). The normalised innovations squared of each (recovered from obs_innovation, the
    low-passed root) summed from sample 10, and the softest interior minimum within 25 % of the
    smallest, taken when its sum is 10 % below the active candidate's, give the bank's
    belt_identified in every sample from the 30th to the release; before that it is the candidate
    nearest belt_stiffness."""
    r, params = _throw(fmu_file, {"belt_stiffness_Nm_per_rad": 80.0})
    ident = r.column("belt_identified")
    k_rel = int(np.flatnonzero(r.column("release"))[0])
    inputs = np.column_stack([r.column(n) for n in INPUTS])[:k_rel]
    times = r.column("time")[:k_rel]
    nis = np.empty((len(GRID), k_rel))
    with ControllerFMU(fmu_file) as ctl:
        for i, k in enumerate(GRID):
            ctl.start_throw({**params, "belt_identify": 0, "belt_stiffness": float(k)}, inputs[0])
            low = np.empty(k_rel)
            for j in range(k_rel):
                ctl.sample(float(times[j]), inputs[j])
                low[j] = ctl.get(["obs_innovation"])[0] ** 2
            nis[i] = (low - (1.0 - ALPHA) * np.concatenate([[0.0], low[:-1]])) / ALPHA
    nearest = int(np.argmin(np.abs(np.log(GRID / 400.0))))
    assert np.all(ident[:SKIP + WAIT - 1] == GRID[nearest])
    active, checked = nearest, 0
    for j in range(SKIP + WAIT - 1, k_rel):
        sums = nis[:, SKIP:j + 1].sum(axis=1)
        choice = _softest_minimum(list(sums), active)
        if sums[choice] < (1.0 - HYSTERESIS) * sums[active]:
            active = choice
        assert ident[j] == pytest.approx(GRID[active], rel=1e-12), j
        checked += 1
    assert checked >= 20 and ident[k_rel - 1] == pytest.approx(GRID[3], rel=1e-12)   # 79.6 N m/rad


@pytest.mark.parametrize("belt", [80.0, 150.0, 200.0, 1000.0])
def test_an_unknown_belt_is_found_within_a_grid_step_and_the_hit_follows(fmu_file, belt):
    """The plant's belt unknown to the controller (belt_stiffness 400), three fresh throws of the
    disturbed plant: with belt_identify = 1 the belt identified by the release is within a grid step
    (26 %) of the plant's (measured: 80, 159, 200 N m/rad in every throw, 798 or 1005 for 1000:
    the hysteresis keeps a neighbour whose sum is within 10 %). On the soft belts
    the hit follows: mean |e| 3.3-3.8 mm with the bank against 18-49 mm with belt_identify = 0
    (the observer keeping 400); at 1000 N m/rad both are within a few mm."""
    on, off = [], []
    for t in range(3):
        r, _ = _throw(fmu_file, {"belt_stiffness_Nm_per_rad": belt}, throw_index=t)
        k_rel = int(np.flatnonzero(r.column("release"))[0])
        assert abs(math.log(r.column("belt_identified")[k_rel] / belt)) <= math.log(1.26) + 0.01, t
        on.append(abs(r.target_error))
        r0, _ = _throw(fmu_file, {"belt_stiffness_Nm_per_rad": belt}, {"belt_identify": 0}, throw_index=t)
        assert np.all(r0.column("belt_identified") == 400.0)
        off.append(abs(r0.target_error))
    assert np.mean(on) < 0.006
    if belt <= 200.0:
        assert np.mean(off) > 0.013 and np.mean(off) > 3 * np.mean(on)


@pytest.mark.parametrize("controller", [{"mode": 0}, {"output_delay": 1}, {"link_state_source": 0}])
def test_where_the_bank_does_not_apply_it_changes_nothing(fmu_file, controller):
    """The nominal compensator (mode 0), a parallel-stepping master (output_delay = 1) and the
    motor encoders (link_state_source = 0): belt_identify = 1 and 0 give the same outputs in every
    sample, bit for bit, and belt_identified is belt_stiffness throughout."""
    plant = {"belt_stiffness_Nm_per_rad": 150.0}
    on, _ = _throw(fmu_file, plant, controller)
    off, _ = _throw(fmu_file, plant, {**controller, "belt_identify": 0})
    assert np.array_equal(on.data, off.data)
    assert np.all(on.column("belt_identified") == 400.0)


def test_bad_ranges_are_refused_naming_the_parameter(fmu_file):
    with pytest.raises(ControllerError, match="Parameter belt_identify_hi = 800: must be at least "
                                              "twice belt_identify_lo"):
        _throw(fmu_file, {}, {"belt_identify_lo": 500.0, "belt_identify_hi": 800.0})
    with pytest.raises((ControllerError, ValueError), match="belt_identify_points"):
        _throw(fmu_file, {}, {"belt_identify_points": 40})


def test_a_range_the_observer_cannot_model_leaves_the_bank_out_with_one_warning(fmu_file):
    """Candidates the observer cannot model (2e5 to 1e6 N m/rad: far more than 32 RK4 substeps per
    sample) are not a reason to refuse the controller, which does not need them: the throw runs
    with the observer at belt_stiffness, bit for bit the throw with belt_identify = 0, and one
    warning names belt_identify_hi and says why."""
    scenario = load_scenario()
    params = scenario.controller_parameters({**PRESETS["proposed"], "belt_identify_lo": 2e5,
                                             "belt_identify_hi": 1e6})
    with ControllerFMU(fmu_file) as ctl:
        ctl.slave.setDebugLogging(True, [])
        r = master.run_throw(ctl, make_plant(scenario, scenario.experiment.seed, 0), params)
        warnings = [m for m in ctl.messages if "belt_identify = 1 is left out" in m]
    assert len(warnings) == 1 and "only 0 of the 21" in warnings[0] and "belt_identify_hi = 1e+06" in warnings[0]
    assert np.all(r.column("belt_identified") == 400.0)
    off, _ = _throw(fmu_file, {}, {"belt_identify": 0})
    assert np.array_equal(r.data, off.data)


def test_identification_is_on_by_default_and_finds_an_unknown_belt(fmu_file):
    """The FMU's default belt_identify is 1 (the proposed preset sets nothing): an 80 N m/rad belt
    the controller takes for 400 is identified within a grid step by the release, as with
    belt_identify = 1 given, bit for bit; the presets nominal and paper set it to 0."""
    assert "belt_identify" not in PRESETS["proposed"]
    assert PRESETS["nominal"]["belt_identify"] == 0 and PRESETS["paper"]["belt_identify"] == 0
    start = {v.name: v.start for v in read_model_description(str(fmu_file)).modelVariables}
    assert int(start["belt_identify"]) == 1
    scenario = load_scenario(overrides={"plant": {"belt_stiffness_Nm_per_rad": 80.0}})
    params = scenario.controller_parameters(PRESETS["proposed"])
    assert "belt_identify" not in params
    with ControllerFMU(fmu_file) as ctl:
        r = master.run_throw(ctl, make_plant(scenario, scenario.experiment.seed, 0), params)
    k_rel = int(np.flatnonzero(r.column("release"))[0])
    assert abs(math.log(r.column("belt_identified")[k_rel] / 80.0)) <= math.log(1.26) + 0.01
    given, _ = _throw(fmu_file, {"belt_stiffness_Nm_per_rad": 80.0})
    assert np.array_equal(r.data, given.data)


def test_the_gains_kept_across_throws_change_nothing(fmu_file):
    """The bank's candidate gains are designed once per instance (for the nominal model, the
    planned release configuration and the grid) and kept across resets: a throw on an instance
    that has thrown before (the same design: the gains taken from its cache; then another
    nominal model: designed again) is bit for bit the throw of a fresh instance."""
    scenario = load_scenario(overrides={"plant": {"belt_stiffness_Nm_per_rad": 150.0}})
    other = load_scenario(overrides={"plant": {"belt_stiffness_Nm_per_rad": 150.0},
                                     "nominal_model": {"scale": 0.7}})
    plans = [(scenario, 0), (scenario, 1), (other, 2), (scenario, 3)]
    fresh = []
    for sc, t in plans:
        with ControllerFMU(fmu_file) as ctl:
            fresh.append(master.run_throw(ctl, make_plant(sc, 1, t), sc.controller_parameters(PRESETS["proposed"])))
    with ControllerFMU(fmu_file) as ctl:
        for (sc, t), f in zip(plans, fresh):
            r = master.run_throw(ctl, make_plant(sc, 1, t), sc.controller_parameters(PRESETS["proposed"]))
            assert np.array_equal(r.data, f.data), t
    assert len({round(float(f.target_error), 12) for f in fresh}) == 4     # four different throws


def test_output_delay_with_identification_warns_naming_the_parameter(fmu_file):
    """With output_delay = 1 the bank is not offered: belt_identify = 1 there is not silently
    ignored, one warning per throw names it (and output_delay); the throw is the one with
    belt_identify = 0."""
    scenario = load_scenario()
    params = scenario.controller_parameters({**PRESETS["proposed"], "output_delay": 1})
    with ControllerFMU(fmu_file) as ctl:
        ctl.slave.setDebugLogging(True, [])
        master.run_throw(ctl, make_plant(scenario, 1, 0), params)
        warnings = [m for m in ctl.messages if "belt_identify = 1 is not used with output_delay = 1" in m]
    assert len(warnings) == 1
