"""`import cosim` offers every job, one call each: the names exist and do what they say."""
from __future__ import annotations

import math

import pytest
from PIL import Image

import cosim

JOBS = ("simulate_throw", "run_experiment", "run_campaign", "calibrate_belt", "plan", "build", "plot_result")


def test_import_cosim_exports_every_job():
    assert set(JOBS) <= set(cosim.__all__)
    assert all(callable(getattr(cosim, name)) for name in JOBS)


def test_plan_chooses_a_release_point_and_plans_the_throw_through_it():
    design = cosim.plan(n=60, weight=0.5, snap=0.006)
    assert (design.plan.x_r, design.plan.y_r) == (design.x_r, design.y_r)
    assert design.maps.feasible.any() and math.isfinite(design.criterion)
    k = design.plan.t_r / 0.006
    assert abs(k - round(k)) < 1e-9, "snap puts the planned release on a sample"
    e_pos, e_vel = design.sensitivity
    assert 0 < e_pos < 1 and 0 < e_vel < 1


@pytest.mark.parametrize("kwargs, words", [({"weight": 1.5}, ["weight = 1.5", "[0, 1]"]),
                                           ({"snap": -1.0}, ["snap [s] = -1.0"]),
                                           ({"n": 5}, ["grid = 5", "[10, 600]"])])
def test_plan_refuses_bad_arguments_naming_them(kwargs, words):
    with pytest.raises(ValueError) as info:
        cosim.plan(**kwargs)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_plot_result_draws_a_throw_into_a_png(recorded_throw, tmp_path):
    path = tmp_path / "throw.png"
    fig = cosim.plot_result(recorded_throw.result, filename=path)
    assert len(fig.axes) == 5                     # four panels over time and the flight path
    with Image.open(path) as im:
        assert im.size[0] > 400 and im.size[1] > 400
    fig = cosim.plot_result(recorded_throw.result, names=["tau1", ("e1", "e2")])
    assert len(fig.axes) == 3


def test_plot_result_refuses_a_column_the_trace_lacks(recorded_throw):
    with pytest.raises(ValueError, match="no column 'bogus'"):
        cosim.plot_result(recorded_throw.result, names=["bogus"])


def test_build_returns_the_controller_fmu_and_refuses_an_unknown_version(fmu_file):
    paths = cosim.build(fmi=2, system=False)
    assert paths == {"controller_fmi2": fmu_file}
    with pytest.raises(ValueError, match="fmi = 4"):
        cosim.build(fmi=4)
