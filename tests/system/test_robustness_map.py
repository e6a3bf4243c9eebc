"""studies/robustness_map.py, the robustness map's runner, on a grid of one point: the campaign files
it writes say what each belt mode gives the controller's observer, and a calibrated map runs end
to end (the full map is run on purpose: python studies/robustness_map.py)."""
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "studies"))
import robustness_map as rm  # noqa: E402
from cosim.campaign_file import load_campaign  # noqa: E402


def test_campaign_files_give_the_observer_the_belt_the_mode_says(tmp_path, fmu_file):
    grid = rm.Grid(belts_Nm_per_rad=(200.0,), object_masses_kg=(0.01,), model_scales=(1.0,),
                   gain_factors=(1.0,), marks=("paper",), throws=2)
    for belt, model, want in ((None, None, None), (200.0, None, 200.0), (200.0, 210.5, 210.5)):
        path = tmp_path / f"c_{belt}_{model}.toml"
        path.write_text(rm.campaign_toml(grid, 1.0, "paper", None, belt, model))
        spec, base, per_point = load_campaign(path, fmu_file)[:3]
        assert base.controller.get("belt_stiffness") == want
        # given a belt, the observer keeps it; without one it identifies the belt in the throw
        assert base.controller.get("belt_identify") == (None if belt is None else 0)
        if belt is not None:
            assert base.plant.belt_stiffness_Nm_per_rad == belt
    with pytest.raises(ValueError, match="belt_mode = 'guess'"):
        rm.run_map(grid, tmp_path / "x", belt_mode="guess")


def test_a_calibrated_map_of_one_point_runs_and_says_which_belt_the_observer_had(tmp_path):
    grid = rm.Grid(belts_Nm_per_rad=(200.0,), object_masses_kg=(0.01,), model_scales=(1.0,),
                   gain_factors=(1.0,), marks=("paper",), throws=2, controllers=("nominal", "proposed"))
    calibrations = rm.belt_calibrations(grid)
    k = calibrations[(200.0, 0.01, 1.0)]
    assert set(calibrations) == {(200.0, 0.01, 1.0)} and abs(k / 200.0 - 1.0) <= 0.1
    points = rm.run_map(grid, tmp_path, workers=1, progress=False, belt_mode="calibrated",
                        calibrations=calibrations)
    assert len(points) == 1 and set(points[0].by_controller) == {"nominal", "proposed"}
    pro = points[0].by_controller["proposed"]
    assert pro["throws"] == 2 and pro["refused"] == 0
    assert pro["mean_abs_m"] < points[0].by_controller["nominal"]["mean_abs_m"]
    md = rm.markdown(points, grid, "calibrated", calibrations)
    assert f"200 -> {k:.0f}-{k:.0f}" in md
    toml = (tmp_path / "campaigns" / "kd1_paper_belt200_m10g_x1.toml").read_text()
    assert f"belt_stiffness = {k!r}" in toml
    # --replot draws the same table again from the files the map wrote, without a throw
    rm.write_csv(points, tmp_path / "robustness.csv")
    rm.write_calibrations(calibrations, tmp_path / "calibrations.csv")
    assert rm.main(["--replot", "--belt-calibrated", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "robustness.md").read_text() == md
    assert (tmp_path / "robustness.png").stat().st_size > 10_000
    again, cal_again = rm.read_results(tmp_path)
    assert cal_again == calibrations and again[0].by_controller["proposed"]["mean_abs_m"] == pro["mean_abs_m"]
    with pytest.raises(FileNotFoundError, match="no .*robustness.csv"):
        rm.read_results(tmp_path / "nothing")


def test_calibrated_campaigns_are_one_per_robot_with_its_own_calibration(tmp_path, fmu_file):
    """--belt-calibrated: one campaign per (belt, object, model scale), each giving the observer that
    robot's calibrated belt and running exactly that plant and nominal model."""
    grid = rm.Grid(belts_Nm_per_rad=(200.0,), object_masses_kg=(0.01, 0.1), model_scales=(0.5, 1.0),
                   gain_factors=(1.0,), marks=("paper",), throws=1)
    campaigns = rm._campaigns_of(grid, "calibrated")
    assert campaigns == [(200.0, (0.01, 0.5)), (200.0, (0.01, 1.0)), (200.0, (0.1, 0.5)), (200.0, (0.1, 1.0))]
    assert rm._campaigns_of(grid, "known") == [(200.0, None)] and rm._campaigns_of(grid, "default") == [(None, None)]
    one = rm.Grid(**{**grid.__dict__, "object_masses_kg": (0.1,), "model_scales": (0.5,)})
    path = tmp_path / "c.toml"
    path.write_text(rm.campaign_toml(one, 1.0, "paper", None, 200.0, 187.5))
    spec, base, per_point = load_campaign(path, fmu_file)[:3]
    assert len(spec.points) == 1 and spec.points[0] == {"plant.object_mass_kg": 0.1, "nominal_model.scale": 0.5}
    assert base.controller.get("belt_stiffness") == 187.5 and base.plant.belt_stiffness_Nm_per_rad == 200.0


# --- the extended map (--extended): robots the FMU's defaults are told nothing of ---------------

PAPER_CONTROLLER = {"x_r": 0.265, "y_r": 0.54, "t_t": 0.8, "t_c": 0.025, "release_on_grid": 2, "t_r_target": 0.324}


def test_extended_campaign_files_set_exactly_the_axes_and_tell_the_controller_nothing(tmp_path, fmu_file):
    from cosim.scenario import ESTIMATE_OF, load_scenario
    from plant import rigid_parameters
    want = {
        "lat8": {"disturbance.latency_mean_s": 0.008, "disturbance.encoder_counts_per_rev": 131072,
                 "disturbance.encoder_noise_rad": 1e-5, "nominal_model.scale": 0.8, "plant.air_drag": False},
        "enc12": {"disturbance.latency_mean_s": 0.002, "disturbance.encoder_counts_per_rev": 4096,
                  "disturbance.encoder_noise_rad": 1e-5, "nominal_model.scale": 0.8, "plant.air_drag": False},
        "lat5_drag_A": {"disturbance.latency_mean_s": 0.005, "disturbance.encoder_counts_per_rev": 131072,
                        "disturbance.encoder_noise_rad": 1e-5, "nominal_model.M11": 1.3, "nominal_model.M12": 1.0,
                        "nominal_model.M22": 0.7, "nominal_model.Mg1": 1.2, "nominal_model.Mg2": 0.8,
                        "nominal_model.D1": 1.0, "nominal_model.D2": 0.6, "nominal_model.F1": 1.2,
                        "nominal_model.F2": 0.6, "plant.air_drag": True},
    }
    for name, settings in want.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(rm.extended_toml(rm.EXTENDED_BY_NAME[name], throws=3, controllers=("nominal", "proposed")))
        spec, base, per_point = load_campaign(path, fmu_file)[:3]
        assert spec.points == [settings] and spec.throws_per_point == 3
        assert spec.controllers == ["nominal", "proposed"]
        # nothing told: the controller table is the paper scenario's, the FMU's release_latency default
        assert base.controller == PAPER_CONTROLLER and per_point[0]["controller"] == PAPER_CONTROLLER
        assert per_point[0]["plant"]["release_latency_s"] == 0.0          # the latency is the solenoid's
        assert per_point[0]["plant"]["belt_stiffness_Nm_per_rad"] == 400.0
        scenario = load_scenario(overrides=per_point[0])
        true = rigid_parameters(scenario.model_plant())
        factors = {k: settings.get(f"nominal_model.{k}", settings.get("nominal_model.scale")) for k in true}
        # the initial estimates the FMU gets are the true parameters times the point's factors
        for fmu_name, value in scenario.nominal_estimates().items():
            k = ESTIMATE_OF[fmu_name]
            assert abs(value - true[k] * factors[k]) <= 1e-12 * abs(true[k]), (name, fmu_name)
    # the shape is wrong in shape, not in scale: some parameters heavy, some light
    shape = rm.SHAPES[rm.EXTENDED_BY_NAME["shapeA"].shape]
    assert max(shape.values()) > 1.0 > min(shape.values())


def test_extended_map_rejects_bad_points_and_options(capsys):
    for argv, message in ((["--extended", "--points", "lat9"], "--points 'lat9': unknown point 'lat9'; allowed"),
                          (["--points", "lat8"], "--points lat8: only with --extended"),
                          (["--extended", "--belt-known"], "--belt-known with --extended"),
                          (["--extended", "--throws", "0"], "--throws 0: allowed: an integer in [1, 1000]"),
                          (["--extended", "--seed", "-1"], "--seed -1: allowed: an integer in [0, 2**63 - 1]")):
        with pytest.raises(SystemExit):
            rm.main(argv)
        assert message in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"latency_s = 0.2; allowed: \[0.0, 0.1\] s"):
        rm.Robot("x", latency_s=0.2)
    with pytest.raises(ValueError, match="encoder = '2\\^10'; allowed: 2\\^17\\+10urad"):
        rm.Robot("x", encoder="2^10")


def test_a_small_extended_map_runs_end_to_end(tmp_path):
    robots = (rm.EXTENDED_BY_NAME["base"], rm.EXTENDED_BY_NAME["lat8"])
    results = rm.run_extended(robots, tmp_path, throws=2, controllers=("nominal", "proposed"), workers=1,
                              progress=False)
    assert [r.robot.name for r in results] == ["base", "lat8"]
    for r in results:
        assert set(r.by_controller) == {"nominal", "proposed"}
        pro = r.by_controller["proposed"]
        assert pro["throws"] == 2 and pro["refused"] == 0 and pro["hits"] == 2
        assert math.isfinite(pro["mean_abs_late_m"])
    # the plant's solenoid had the latency the point says (the object leaves that long after the
    # release sample, give or take its 0.5 ms jitter and the sub-sample delay)
    from cosim.store import read_parquet
    for name, lo, hi in (("base", 0.0, 0.004), ("lat8", 0.0065, 0.0105)):
        rows = [x for x in read_parquet(tmp_path / "campaigns_extended" / name / "results.parquet")
                if x["controller"] == "nominal"]
        assert all(x["disturbance.latency_mean_s"] == rm.EXTENDED_BY_NAME[name].latency_s for x in rows)
        lag = sum(x["release_instant_s"] - x["release_s"] for x in rows) / len(rows)
        assert lo < lag < hi, (name, lag)
    md = rm.extended_markdown(results, 2)
    assert "| lat8 | 8 | 2^17+10urad | x0.8 | off |" in md and "2 points;" in md
    rm.write_extended_csv(results, tmp_path / "robustness_extended.csv")
    assert rm.main(["--extended", "--replot", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "robustness_extended.md").read_text() == md
    assert (tmp_path / "robustness_extended.png").stat().st_size > 10_000
    again = rm.read_extended(tmp_path)
    assert again[1].robot == robots[1]
    assert again[1].by_controller["proposed"]["mean_abs_m"] == results[1].by_controller["proposed"]["mean_abs_m"]
