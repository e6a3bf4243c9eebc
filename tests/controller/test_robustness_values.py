"""Bad values, FMI 2 and FMI 3: NaN and infinite inputs and parameters are refused and the old
value kept; a NaN measurement during a throw is exactly a held measurement; absurd finite inputs
never give a NaN or out-of-limit torque nor poison the estimates; the min/max of the model
descriptions are what the setters enforce."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.fmus import build_fmu, builder
from cosim.controller_fmu import ControllerError, ControllerFMU, INPUTS
from cosim.scenario import load_scenario

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
ROWS = builder().table()
# parameters that must be strictly positive: the XML can only say min="0", the setter refuses 0 too
STRICT = {r.name for r in ROWS if r.min_exclusive}
# the variables with a min or a max in the table
RANGED = {r.name for r in ROWS if r.min is not None or r.max is not None}


@pytest.fixture(scope="module")
def recorded(recorded_throw):
    """Parameters and per-sample inputs of one fmpy co-simulated throw (tests/conftest.py)."""
    return recorded_throw.params, recorded_throw.inputs


def _set(ctl, name, value):
    """Status of setting one variable (0 OK, 3 error), with fmpy's spelling of the version."""
    try:
        ctl.set_values({name: value})
        return 0
    except ControllerError:
        return 3


def _get(ctl, name):
    return ctl.get([name])[0]


def _in_init(ctl, start_time=0.0):
    s = ctl.slave
    if ctl.fmi_version == 3:
        s.enterInitializationMode(startTime=start_time)
    else:
        s.setupExperiment(startTime=start_time)
        s.enterInitializationMode()


@pytest.mark.parametrize("version", [2, 3])
def test_nan_and_inf_are_refused_for_every_real_parameter_and_input(version):
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        _in_init(ctl)
        names = [v.name for v in ctl.model_description.modelVariables
                 if v.causality in ("parameter", "input") and v.type in ("Real", "Float64")]
        assert sorted(names) == sorted(r.name for r in ROWS if r.causality in ("parameter", "input")
                                       and r.type == "Real")   # every Real parameter and input of the table
        for name in names:
            before = _get(ctl, name)
            for bad in (math.nan, math.inf, -math.inf):
                n0 = len(ctl.messages)
                assert _set(ctl, name, bad) == 3, name
                assert any(name in m and ("NaN" in m or "infinite" in m) for m in ctl.messages[n0:]), name
                assert _get(ctl, name) == before, name


@pytest.mark.parametrize("version", [2, 3])
def test_nan_measurement_during_a_throw_acts_as_a_held_measurement(recorded, version):
    """setReal(NaN) mid-throw is refused, the FMU keeps the previous input, and the step goes on:
    the outputs equal those of a run where that sample's input is the previous one."""
    params, inputs = recorded
    hit = [5, 40, 51, 53, 70]                       # adaptation, release window, after release
    held = inputs.copy()
    for k in hit:
        held[k] = held[k - 1]
    runs = []
    for feed, nan in ((held, False), (inputs, True)):
        with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
            ctl.start_throw(params, feed[0])
            out = np.empty((len(feed), len(ctl.output_names)))
            for k, u in enumerate(feed):
                if nan and k in hit:
                    with pytest.raises(ControllerError, match="value refused"):
                        ctl.sample(k * ctl.Ts, (math.nan, -math.nan, math.inf, -math.inf))
                    # sample() raises after its doStep: that step ran with the kept inputs
                    assert ctl.get(INPUTS) == list(held[k])
                else:
                    ctl.sample(k * ctl.Ts, u)
                ctl.outputs(into=out[k])
            runs.append(out)
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("version", [2, 3])
def test_absurd_finite_inputs_never_give_nan_torque_or_estimates(version):
    """Random sensor garbage up to +-DBL_MAX at 30 % of the samples of 20 throws: tau1/tau2 are
    finite and within the limits, estimates, t_R and e_y_pred stay finite, and the overflow is
    logged once as a warning (only the error outputs e, e', tau_f may overflow to +-inf)."""
    rng = np.random.default_rng(6)
    garbage = np.array([0.0, 0.3, -1.0, 1e3, -1e8, 1e150, -1e300, 1.7e308, -1.7e308, 5e-324])
    params = load_scenario().controller_parameters(2)
    may_overflow = {"tau_f1", "tau_f2", "e1", "e2", "e1_dot", "e2_dot"}
    warned = 0
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        for _ in range(20):
            ctl.start_throw(params, (0.0, 0.0, 0.0, 0.0))
            ctl.slave.setDebugLogging(True, [])
            for k in range(140):
                u = rng.choice(garbage, size=4) if rng.random() < 0.3 else (0.1, 0.05, 0.0, 0.0)
                ctl.sample(k * ctl.Ts, u)
                out = dict(zip(ctl.output_names, ctl.outputs()))
                bad = {n for n, x in out.items() if not math.isfinite(x)}
                assert bad <= may_overflow, (k, u, bad)
                assert abs(out["tau1"]) <= 40.0 and abs(out["tau2"]) <= 20.0
            warned += sum("overflow the controller" in m for m in ctl.messages)
    assert 1 <= warned <= 20


def _ranges(fmi_version: int) -> dict:
    """name -> (min, max, start) as the built FMU's model description states them."""
    from fmu_helpers import fmu_xml
    fmi3 = fmi_version == 3
    out = {}
    for el in fmu_xml(build_fmu(fmi_version=fmi_version)).find("ModelVariables"):
        a = dict(el.attrib) if fmi3 else dict(el.attrib, **el[0].attrib)
        if "min" in a or "max" in a:
            out[a["name"]] = (a.get("min"), a.get("max"), a.get("start"))
    return out


def test_both_descriptions_declare_the_same_ranges():
    r2 = _ranges(2)
    r3 = _ranges(3)
    assert r2 == r3
    assert r2["mode"] == ("0", "2", "2") and float(r2["Ts"][0]) == 0 and r2["n_mod_after"][0] == "0"
    assert set(r2) == RANGED and STRICT <= RANGED


@pytest.mark.parametrize("version", [2, 3])
def test_setters_enforce_exactly_the_declared_min_and_max(version):
    """Below min (by one ulp) and above max (by one ulp, or 1 for an Integer) are refused with an
    'out of range' message; min itself is refused only for the strictly positive ones; start, min
    (where allowed), max and a value well inside are accepted."""
    ranges = _ranges(version)
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        _in_init(ctl)
        for name, (lo, hi, start) in ranges.items():
            integer = ctl.variables[name].type in ("Integer", "Int32")
            num = int if integer else float
            lo, hi, start = num(lo), (None if hi is None else num(hi)), num(start)
            below = lo - 1 if integer else math.nextafter(lo, -math.inf)
            bad = [below] + ([lo] if name in STRICT else [])
            if hi is not None:
                bad.append(hi + 1 if integer else math.nextafter(hi, math.inf))
            for value in bad:
                n0 = len(ctl.messages)
                assert _set(ctl, name, value) == 3, (name, value)
                assert any(name in m and ("range" in m or "invalid" in m) for m in ctl.messages[n0:]), name
            good = [start, 1e-300 if name in STRICT else lo] + ([] if hi is None else [hi])
            for value in good:
                assert _set(ctl, name, value) == 0, (name, value)
            assert _set(ctl, name, start) == 0


@pytest.mark.parametrize("version", [2, 3])
def test_out_of_range_parameter_leaves_the_throw_plannable(version):
    """After refused values the start values are still in place: the throw plans as usual."""
    params = load_scenario().controller_parameters(2)
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        _in_init(ctl)
        for name in ("Ts", "KD1", "gamma2_F2", "tau_max2"):
            assert _set(ctl, name, -1.0) == 3
        assert _set(ctl, "mode", 7) == 3 and _set(ctl, "n_mod_after", -1) == 3
        ctl.set_values(params)
        try:
            ctl.slave.exitInitializationMode()
        except FMICallException:
            pytest.fail("\n".join(ctl.messages))
        assert _get(ctl, "k_r_plan") > 0
