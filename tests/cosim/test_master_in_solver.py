"""The master's in-solver path (cosim.master.run_throw's in-solver path, the default for ArmPlant):
the same throw as the per-sample master, bit for bit, for every controller, both FMI versions,
disturbed plants, the trace and the link encoder; the per-sample loop for a plant without
run_samples; the paper experiment's table1.csv identical; the FMU's lean sampler and batched
setters equal to the plain calls."""
from __future__ import annotations

import math

import numpy as np
import pytest

import cosim
from cosim import master
from cosim.controller_fmu import ControllerError, ControllerFMU, ThrowRefused
from cosim.fmus import build_fmu
from cosim.presets import PRESETS
from cosim.scenario import load_scenario
from cosim.tasks import make_plant

FIELDS = ("columns", "units", "release_time", "predicted_error", "target_error", "flight", "final_estimates",
          "planned_release_time", "log", "saturated_samples")


def assert_same_throw(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), f
        else:
            assert x == y, f
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data, equal_nan=True)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def controller(request, fmu_file):
    path = fmu_file if request.param == 2 else build_fmu(fmi_version=3)
    with ControllerFMU(path) as c:
        yield c


@pytest.mark.parametrize("preset", ["nominal", "adaptive", "paper", "proposed"])
@pytest.mark.parametrize("seed, throw", [(None, None), (1, 0), (4, 3)])
def test_in_solver_is_the_per_sample_master_bit_for_bit(controller, scenario, preset, seed, throw):
    params = scenario.controller_parameters(PRESETS[preset])
    for record in (True, False):
        fast = master.run_throw(controller, make_plant(scenario, seed, throw), params, record=record)
        slow = master.run_throw(controller, make_plant(scenario, seed, throw), params, record=record,
                                in_solver=False)
        assert_same_throw(fast, slow)
    assert slow.flight["status"] in ("hit", "landed")


def test_in_solver_with_the_link_encoder_and_a_short_t_max(controller, scenario):
    params = scenario.controller_parameters({"mode": 2, "link_state_source": 2})
    for t_max in (2.0, 0.3):            # 0.3 s: the arm still holds the object, flown out after
        fast = master.run_throw(controller, make_plant(scenario, 2, 1), params, t_max=t_max)
        slow = master.run_throw(controller, make_plant(scenario, 2, 1), params, t_max=t_max, in_solver=False)
        assert_same_throw(fast, slow)


def test_a_reused_plant_gives_the_throws_of_new_ones(controller, scenario):
    params = scenario.controller_parameters(PRESETS["proposed"])
    reused = make_plant(scenario, None, None)
    for throw in range(3):
        reused.configure(make_plant(scenario, 7, throw).config)
        fast = master.run_throw(controller, reused, params, record=False)
        slow = master.run_throw(controller, make_plant(scenario, 7, throw), params, record=False, in_solver=False)
        assert_same_throw(fast, slow)


class SteppedOnly:
    """A plant with the stepping interface of plant/README.md and no run_samples (another plant)."""

    def __init__(self, plant):
        self._p = plant

    def __getattr__(self, name):
        if name == "run_samples":
            raise AttributeError(name)
        return getattr(self._p, name)


def test_a_plant_without_run_samples_is_stepped_per_sample(controller, scenario, monkeypatch):
    params = scenario.controller_parameters(PRESETS["proposed"])
    called = []
    monkeypatch.setattr(master._Throw, "in_solver", lambda self: called.append(1))
    other = master.run_throw(controller, SteppedOnly(make_plant(scenario, 1, 0)), params)
    assert not called
    monkeypatch.undo()
    assert_same_throw(other, master.run_throw(controller, make_plant(scenario, 1, 0), params))
    with pytest.raises(TypeError, match="in_solver=True needs a plant with run_samples"):
        master.run_throw(controller, SteppedOnly(make_plant(scenario, 1, 0)), params, in_solver=True)


def test_a_refused_throw_is_refused_alike(controller, scenario):
    params = scenario.controller_parameters({"mode": 2, "tau_max1": 2.0})   # the plan needs more
    errors = []
    for in_solver in (None, False):
        with pytest.raises(ThrowRefused) as exc:
            master.run_throw(controller, make_plant(scenario, None, None), params, in_solver=in_solver)
        errors.append(str(exc.value))
    assert errors[0] == errors[1]


@pytest.mark.parametrize("link", [False, True], ids=["motor encoders", "link encoder"])
def test_the_lean_sampler_gives_what_sample_gives(controller, scenario, link):
    """sampler() with the C exchange (cosim/exchange.c, one call a sample) and without it (four
    ctypes calls) gives what sample() gives, sample by sample, and leaves the FMU in the same state."""
    from cosim import exchange
    assert exchange.library() is not None, exchange.error()    # this machine compiles it: it is used
    params = scenario.controller_parameters(dict(PRESETS["proposed"], **({"link_state_source": 2} if link else {})))
    ref = master.run_throw(controller, make_plant(scenario, 3, 1), params)
    y = [tuple(r) for r in ref.data[:, 2:6]]
    # the link encoder reads the plant's link-2 angle (the recorded throw's true theta2)
    link_angles = [float(a) for a in ref.column("theta2")] if link else [0.0] * len(y)
    out = {}
    for how in ("sample", "exchange", "four calls"):
        controller.start_throw(params, y[0])
        fn = (controller.sample if how == "sample" else controller.sampler(exchange=how == "exchange"))
        out[how] = [tuple(fn(k * controller.Ts, y[k], link_angles[k])) for k in range(len(y))]
        out[how + " outputs"] = controller.outputs().tolist()
    assert out["sample"] == out["exchange"] == out["four calls"]
    assert out["sample outputs"] == out["exchange outputs"] == out["four calls outputs"]
    assert any(s[2] for s in out["exchange"]) and any(s[3] for s in out["exchange"])   # released, with a delay
    for ex in (True, False):
        controller.start_throw(params, y[0])
        fn = controller.sampler(exchange=ex)
        fn(0.0, y[0])
        with pytest.raises(ControllerError, match="failed at t = 0.1000 s with status Error"):
            fn(0.1, y[1])                   # not the FMU's time: the FMU's error, with its log


def test_parameters_set_in_one_call_per_type_report_the_first_bad_one_by_name(controller, scenario):
    params = scenario.controller_parameters(PRESETS["proposed"])
    controller.start_throw(params, (0.0, 0.0, 0.0, 0.0))
    assert controller.get(["Ts", "mode", "phi1_M11_0"]) == [params["Ts"], 2, params["phi1_M11_0"]]
    bad = dict(params, Ts=-1.0, t_t=-2.0)
    with pytest.raises(ThrowRefused) as exc:
        master.run_throw(controller, make_plant(scenario, None, None), bad)
    assert "setting Ts = -1.0 failed" in str(exc.value) and "t_t" not in str(exc.value).split("failed")[0]
    with pytest.raises(ValueError, match="unknown controller parameter 'no_such'"):
        controller.start_throw(dict(params, no_such=1.0), (0.0, 0.0, 0.0, 0.0))


def test_the_paper_experiment_gives_the_same_table_and_rows_in_the_solver_and_per_sample(
        fmu_file, tmp_path, monkeypatch):
    runs = {}
    for in_solver in (None, False):
        if in_solver is False:
            per_sample = master.run_throw
            monkeypatch.setattr(master, "run_throw", lambda *a, **k: per_sample(*a, **{**k, "in_solver": False}))
        out = tmp_path / f"run-{in_solver}"
        cosim.run_experiment(out=out, fmu=fmu_file, progress=False, workers=1)
        runs[in_solver] = out
    a, b = runs[None], runs[False]
    assert (a / "table1.csv").read_bytes() == (b / "table1.csv").read_bytes()
    rows_a, rows_b = sorted((a / "rows").iterdir()), sorted((b / "rows").iterdir())
    assert [p.name for p in rows_a] == [p.name for p in rows_b] and rows_a
    assert all(p.read_bytes() == q.read_bytes() for p, q in zip(rows_a, rows_b))     # the row store's files
    from cosim.store import read_parquet
    got_a, got_b = read_parquet(a / "results.parquet"), read_parquet(b / "results.parquet")
    assert len(got_a) == 30 and got_a == got_b
    traces = sorted((a / "traces").glob("*.csv"))
    assert traces and all(t.read_bytes() == (b / "traces" / t.name).read_bytes() for t in traces)


def test_a_sampler_used_after_close_is_an_error_not_a_crash(fmu_file, scenario):
    c = ControllerFMU(fmu_file)
    c.start_throw(scenario.controller_parameters(PRESETS["proposed"]), (0.0, 0.0, 0.0, 0.0))
    fn = c.sampler()
    assert len(fn(0.0, (0.0, 0.0, 0.0, 0.0))) == 4
    c.close()
    with pytest.raises(ControllerError, match="sampled after close"):
        fn(0.006, (0.0, 0.0, 0.0, 0.0))


def test_without_a_compiler_the_sampler_makes_the_four_calls(fmu_file, scenario, tmp_path, monkeypatch):
    """No C compiler for cosim/exchange.c (here: $CC fails, in an empty FMU folder): library() is
    None with the reason, nothing half-written stays, and the sampler still samples."""
    from cosim import exchange
    monkeypatch.setattr(exchange, "_state", {})
    monkeypatch.setenv("THROWING_ROBOT_FMU_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "false")
    assert exchange.library() is None and "failed" in exchange.error()
    assert list(tmp_path.iterdir()) == []
    with ControllerFMU(fmu_file) as c:
        c.start_throw(scenario.controller_parameters(PRESETS["proposed"]), (0.0, 0.0, 0.0, 0.0))
        assert len(c.sampler()(0.0, (0.0, 0.0, 0.0, 0.0))) == 4
