"""studies/robustness_map.py, the robustness map's runner, on a grid of one point: the campaign files
it writes say what each belt mode gives the controller's observer, and a calibrated map runs end
to end (the full map is run on purpose: python studies/robustness_map.py)."""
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
