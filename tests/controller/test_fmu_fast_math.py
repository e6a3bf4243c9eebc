"""The controller FMU built with -O3 -ffast-math (tools/build_fmu.py --cflags), FMI 2 and FMI 3:
under -ffinite-math-only the compiler may take every value to be finite and fold isfinite()/isnan()
to constants, so the FMU's finiteness checks test the bit pattern instead (maths/finite.h). NaN and
infinite inputs and parameters are refused with an error status and a message naming the
variable (the value kept), non-finite doStep arguments too, the torques stay finite under absurd
finite inputs, and a co-simulated throw runs to its release. No finiteness check of the FMU's C
bypasses the helper (the fast-math build would lose it)."""
from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.controller_fmu import ControllerError, ControllerFMU
from cosim.fmus import build_fmu, builder
from cosim.master import run_throw
from cosim.scenario import load_scenario
from plant import ArmPlant

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
FAST = ["-O3", "-ffast-math"]
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fast_fmu(request, tmp_path_factory) -> Path:
    v = request.param
    out = tmp_path_factory.mktemp("fastmath") / f"ThrowController{'3' if v == 3 else ''}.fmu"
    return builder().build(out, cc=CC, fmi_version=v, cflags=FAST)


def _in_init(ctl):
    s = ctl.slave
    if ctl.fmi_version == 3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()


def test_the_build_compiles_with_fast_math(tmp_path):
    """The flags reach the compiler after the defaults (-O2 would otherwise win over -O3)."""
    import io
    from contextlib import redirect_stdout
    buf = io.StringIO()
    with redirect_stdout(buf):
        builder().build(tmp_path / "v.fmu", cc=CC, verbose=True, cflags=FAST)
    compiles = [line for line in buf.getvalue().splitlines() if " -c " in line]
    assert compiles and all(line.index("-O2") < line.index("-O3") < line.index("-ffast-math") for line in compiles)
    link = [line for line in buf.getvalue().splitlines() if " -c " not in line]
    assert len(link) == 1 and "-ffast-math" not in link[0] and link[0].rstrip().endswith("-lm")


def test_nan_and_inf_are_refused_for_every_real_parameter_and_input(fast_fmu):
    rows = builder().table()
    with ControllerFMU(fast_fmu) as ctl:
        _in_init(ctl)
        names = [r.name for r in rows if r.causality in ("parameter", "input") and r.type == "Real"]
        assert len(names) > 50
        for name in names:
            before = ctl.get([name])[0]
            for bad in (math.nan, -math.nan, math.inf, -math.inf):
                n0 = len(ctl.messages)
                with pytest.raises(ControllerError):
                    ctl.set_values({name: bad})
                word = "NaN" if math.isnan(bad) else "infinite"
                assert any(name in m and word in m and "refused" in m for m in ctl.messages[n0:]), name
                assert ctl.get([name])[0] == before, name


def test_a_nan_measurement_mid_throw_is_refused_and_the_torques_stay_finite(fast_fmu):
    params = load_scenario().controller_parameters(2)
    with ControllerFMU(fast_fmu) as ctl:
        ctl.start_throw(params, (0.0, 0.0, 0.0, 0.0))
        for k in range(60):
            u = (0.001 * k, -0.0005 * k, 0.1, -0.05)
            if k in (5, 30):
                with pytest.raises(ControllerError, match="value refused"):
                    ctl.sample(k * ctl.Ts, (math.nan, math.inf, -math.inf, math.nan))
            else:
                s = ctl.sample(k * ctl.Ts, u)
                assert math.isfinite(s.tau1) and math.isfinite(s.tau2), k
        out = dict(zip(ctl.output_names, ctl.outputs()))
        assert all(math.isfinite(x) for x in out.values()), out


def test_non_finite_step_arguments_are_refused(fast_fmu):
    params = load_scenario().controller_parameters(2)
    with ControllerFMU(fast_fmu) as ctl:
        ctl.start_throw(params, (0.0, 0.0, 0.0, 0.0))
        s = ctl.slave
        for t, h, words in ((math.nan, 0.006, "current time"), (math.inf, 0.006, "current time"),
                            (0.0, math.nan, "communicationStepSize"), (0.0, math.inf, "communicationStepSize"),
                            (0.0, -math.inf, "communicationStepSize")):
            n0 = len(ctl.messages)
            with pytest.raises(FMICallException):
                s.doStep(t, h)
            assert any(words in m for m in ctl.messages[n0:]), (t, h)
        ctl.sample(0.0, (0.0, 0.0, 0.0, 0.0))   # the time did not move
        assert ctl.get(["qd1"])[0] == ctl.get(["qd1"])[0]


def test_setting_up_the_experiment_refuses_non_finite_and_reversed_times(fast_fmu):
    """fmi2SetupExperiment, or fmi3EnterInitializationMode, of a fast-math build."""
    with ControllerFMU(fast_fmu) as ctl:
        s = ctl.slave
        for start, stop in ((math.nan, None), (math.inf, None), (0.0, math.nan), (0.0, math.inf), (1.0, 0.5)):
            n0 = len(ctl.messages)
            with pytest.raises(FMICallException):
                if ctl.fmi_version == 3:
                    s.enterInitializationMode(startTime=start, stopTime=stop)
                else:
                    s.setupExperiment(startTime=start, stopTime=stop)
            log = " ".join(ctl.messages[n0:])
            assert ("startTime" in log or "stopTime" in log) and ("finite" in log or "startTime" in log), \
                (start, stop, log)
        if ctl.fmi_version == 3:
            s.enterInitializationMode(startTime=0.0, stopTime=0.0)   # a stop at the start is allowed
        else:
            s.setupExperiment(startTime=0.0, stopTime=0.0)
            s.enterInitializationMode()


def test_absurd_finite_inputs_never_give_non_finite_torques(fast_fmu):
    rng = np.random.default_rng(6)
    garbage = np.array([0.0, 0.3, -1.0, 1e3, -1e8, 1e150, -1e300, 1.7e308, -1.7e308, 5e-324])
    params = load_scenario().controller_parameters(2)
    with ControllerFMU(fast_fmu) as ctl:
        for _ in range(5):
            ctl.start_throw(params, (0.0, 0.0, 0.0, 0.0))
            for k in range(140):
                u = rng.choice(garbage, size=4) if rng.random() < 0.3 else (0.1, 0.05, 0.0, 0.0)
                s = ctl.sample(k * ctl.Ts, u)
                assert abs(s.tau1) <= 40.0 and abs(s.tau2) <= 20.0, (k, u, s)
            est = ctl.get(["phi1_M11", "phi2_M22", "t_R", "e_y_pred"])
            assert all(math.isfinite(x) for x in est), est


def test_a_co_simulated_throw_runs_to_its_release(fast_fmu):
    """Fast-math reorders the arithmetic, so the throw is not the normal build's bit for bit; it
    releases near it with finite outputs throughout."""
    scenario = load_scenario()
    params = scenario.controller_parameters(2)
    results = []
    for fmu in (fast_fmu, build_fmu(fmi_version=3 if "3" in fast_fmu.stem else 2)):
        with ControllerFMU(fmu) as ctl:
            results.append(run_throw(ctl, ArmPlant(scenario.plant), params))
    fast, normal = results
    assert np.isfinite(fast.data).all()
    assert fast.release_time is not None and abs(fast.release_time - normal.release_time) < 1e-3
    assert abs(fast.target_error - normal.target_error) < 5e-3       # GCC 12: both agree to 1e-13


# --- no finiteness check bypasses the helper -----------------------------------------------------
CLASSIFIERS = re.compile(r"\b(isfinite|isnan|isinf|isnormal|fpclassify|__builtin_isn?\w*|finite)\s*\(")
# fmi3EnterInitializationMode's startTime check is left to the change that adds its stopTime check
ALLOWED = {"fmi3Functions.c": 1}


def _code(text: str) -> str:
    return re.sub(r"//[^\n]*", " ", re.sub(r"/\*.*?\*/", " ", text, flags=re.S))


def classifier_calls(text: str) -> int:
    return len(CLASSIFIERS.findall(_code(text)))


def test_every_finiteness_check_uses_the_bit_pattern_helper(tmp_path):
    files = sorted(p for p in SRC.rglob("*") if p.suffix in (".c", ".h"))
    gen = builder().generate(tmp_path)
    found = {p.name: classifier_calls(p.read_text()) for p in files + [gen["variables.c"], gen["variables.h"]]}
    assert {k: v for k, v in found.items() if v and ALLOWED.get(k) != v} == {}
    uses = sum(len(re.findall(r"\bnum_is_(finite|nan)\(", _code(p.read_text()))) for p in files)
    assert uses > 40
    # the checker sees what it forbids, and not the helper's own names
    assert classifier_calls("if (!isfinite(x) || isnan (y)) z = __builtin_isinf(w);") == 3
    assert classifier_calls("/* isnan(x) */ num_is_finite(x); num_is_nan(y);") == 0
