"""cosim.calibrate / `cosim calibrate-belt`: the belt stiffness for the belt observer found from
nominal throws of the robot (docs/design.md section 6.3): the replay it rests on is exact, it
finds belts below the aliasing limit within 10 %, refuses bad settings naming them, and writes a
scenario file that the other commands take."""
import numpy as np
import pytest

from cosim import master
from cosim.calibrate import _innovation_rms, calibrate_belt
from cosim.scenario import load_scenario
from cosim.controller_fmu import ControllerFMU, INPUTS
from cosim.tasks import make_plant


def _plant(belt):
    return {"plant": {"belt_stiffness_Nm_per_rad": float(belt)}}


def test_replayed_readings_give_the_throw_the_fmu_would_have_made_with_that_belt_model(fmu_file):
    """The calibration replays the encoder readings of a throw made with the default belt model
    (400 N m/rad) into the FMU with another model (150): in mode 0 the torques do not depend on
    the observer, so the replay's torques and obs_innovation equal, bit for bit, those of a throw
    co-simulated with belt_stiffness = 150 from the start."""
    sc = load_scenario(overrides=_plant(150.0))
    base = sc.controller_parameters({"mode": 0})
    with ControllerFMU(fmu_file) as ctl:
        rec = master.run_throw(ctl, make_plant(sc, 1, 0), base)
        ref = master.run_throw(ctl, make_plant(sc, 1, 0), {**base, "belt_stiffness": 150.0})
        inputs = np.column_stack([rec.column(n) for n in INPUTS])
        assert np.array_equal(inputs, np.column_stack([ref.column(n) for n in INPUTS]))
        ctl.start_throw({**base, "belt_stiffness": 150.0}, inputs[0])
        innov, tau = [], []
        for j, t in enumerate(rec.column("time")):
            s = ctl.sample(float(t), inputs[j])
            tau.append((s[0], s[1]))
            innov.append(ctl.get(["obs_innovation"])[0])
    assert np.array_equal(np.array(tau), np.column_stack([ref.column("tau1"), ref.column("tau2")]))
    assert np.array_equal(np.array(innov), ref.column("obs_innovation"))
    assert not np.array_equal(np.array(innov), rec.column("obs_innovation"))


@pytest.mark.parametrize("belt", [80.0, 150.0, 1000.0])
def test_the_calibration_finds_the_plants_belt_within_10_percent(fmu_file, belt):
    """Two nominal throws of the disturbed plant (seed 1), the observer's rigid model fitted too;
    measured: 85.3 (80), 161.5 (150), 1037 (1000) N m/rad; 424.7 for the paper robot's 400. The wrong-belt values of the scan are
    clearly worse: at half the result the rms is at least 15 % higher, and at twice it too for
    the soft belts (for 1000 N m/rad twice the stiffness is already near its alias, whose rms is
    as small: the reason the softest minimum is taken)."""
    cal = calibrate_belt(_plant(belt), fmu=fmu_file)
    assert abs(cal.stiffness / belt - 1.0) <= 0.10
    assert cal.plant_belt == belt and cal.throws == 2 and cal.samples > 50
    grid = dict(cal.scan)
    soft = max(k for k in grid if k <= 0.5 * cal.stiffness)
    stiff = min(k for k in grid if k >= 2.0 * cal.stiffness)
    assert grid[soft] >= 1.15 * cal.rms
    if belt <= 400.0:
        assert grid[stiff] >= 1.15 * cal.rms
    assert "<- chosen" in cal.report()


def test_a_belt_above_the_aliasing_limit_gives_the_softer_equivalent(fmu_file):
    """2500 N m/rad: its belt mode (98 Hz) is above half the sample rate (83 Hz), so a model
    whose mode aliases onto it explains the encoders as well; the softest such value is
    returned (measured 1613 N m/rad), stiffer than anything the observer would confuse with the
    paper robot's belt."""
    cal = calibrate_belt(_plant(2500.0), fmu=fmu_file)
    assert 1000.0 < cal.stiffness < 2600.0


def test_bad_settings_are_refused_all_at_once_naming_each(fmu_file):
    with pytest.raises(ValueError) as exc:
        calibrate_belt(None, throws=0, points=3, stiffness_range=(10.0, 5.0), fmu=fmu_file)
    msg = str(exc.value)
    assert "throws = 0" in msg and "[1, 20]" in msg
    assert "points = 3" in msg and "[5, 64]" in msg
    assert "high must be at least twice low" in msg
    with pytest.raises(ValueError, match=r"stiffness_range high \[N m/rad\] = inf"):
        calibrate_belt(None, stiffness_range=(10.0, float("inf")), fmu=fmu_file)
    with pytest.raises(ValueError, match="two numbers"):
        calibrate_belt(None, stiffness_range=(10.0,), fmu=fmu_file)


def test_a_range_that_misses_the_minimum_says_to_widen_it(fmu_file):
    """The paper robot (400 N m/rad) scanned over [600, 1300]: the rms falls towards the low end."""
    with pytest.raises(ValueError, match=r"smallest at the low end of stiffness_range = \(600, 1300\).*widen"):
        calibrate_belt(None, stiffness_range=(600.0, 1300.0), fmu=fmu_file)


def test_the_cli_writes_a_scenario_file_the_experiment_takes(tmp_path, capsys, fmu_file):
    """`cosim calibrate-belt --config F --write-toml G`: G holds the complete settings of F with
    [controller] belt_stiffness = the result, and loads; a --write-toml that is a folder is
    refused before any throw."""
    from cosim.cli import main
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[plant]\nbelt_stiffness_Nm_per_rad = 150.0\n")
    out = tmp_path / "calibrated.toml"
    assert main(["calibrate-belt", "--config", str(cfg), "--write-toml", str(out)]) == 0
    printed = capsys.readouterr().out
    k = float(printed.split("N m/rad")[0].split(":")[-1])
    sc = load_scenario(out)
    assert sc.controller["belt_stiffness"] == pytest.approx(k, abs=0.051)
    assert abs(k / 150.0 - 1.0) <= 0.10
    assert sc.plant.belt_stiffness_Nm_per_rad == 150.0
    assert main(["calibrate-belt", "--write-toml", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_a_range_beyond_what_the_observer_can_model_is_refused_naming_it(fmu_file):
    """A stiffness of 1e6 N m/rad needs more than the observer's 32 substeps per sample: the
    range is refused with the FMU's reason, before the scan."""
    with pytest.raises(ValueError, match=r"stiffness_range = \(100, 1e\+06\).*refuses belt_stiffness = 1e\+06.*32 RK4 substeps"):
        calibrate_belt(None, stiffness_range=(100.0, 1e6), fmu=fmu_file)


@pytest.mark.parametrize("belt, mass", [(80.0, 0.01), (80.0, 0.1), (1000.0, 0.1)])
def test_with_a_wrong_nominal_model_the_fitted_model_scale_keeps_the_belt_right(fmu_file, belt, mass, tmp_path):
    """The nominal model at half the truth (nominal_model.scale = 0.5), the object 10 or 100 g: with
    the observer's rigid model fixed to the nominal one (model_scales = (1,)) the soft belt comes
    out 70-110 % too stiff (measured 135-165 N m/rad for 80), because the observer explains the
    wrong model's misfit with a wrong belt; with the scale fitted (the default scales) the fit
    chooses x2, which undoes the error, and the belt is within 10 % (measured 83, 81, 985)."""
    cfg = {"plant": {"belt_stiffness_Nm_per_rad": belt, "object_mass_kg": mass}, "nominal_model": {"scale": 0.5}}
    fitted = calibrate_belt(cfg, fmu=fmu_file)
    assert fitted.model_scale == 2.0 and abs(fitted.stiffness / belt - 1.0) <= 0.10
    assert [s for s, _, _ in fitted.scale_scan] == sorted(s for s, _, _ in fitted.scale_scan)
    assert min(fitted.scale_scan, key=lambda f: f[2])[0] == 2.0
    assert "2 x the nominal model" in fitted.report()
    if belt == 80.0:
        from cosim.calibrate import write_calibrated
        text = write_calibrated(cfg, fitted, tmp_path / "cal.toml", fmu=fmu_file).read_text()
        assert "nominal rigid model x2" in text and load_scenario(tmp_path / "cal.toml").controller[
            "belt_stiffness"] == fitted.stiffness
        fixed = calibrate_belt(cfg, model_scales=(1.0,), fmu=fmu_file)
        assert fixed.stiffness > 1.5 * belt and fixed.model_scale == 1.0 and len(fixed.scale_scan) == 1


def test_bad_model_scales_are_refused_naming_them(fmu_file):
    with pytest.raises(ValueError, match=r"model_scales = 0\.01.*\[0\.1, 10\]"):
        calibrate_belt(None, model_scales=(0.01, 1.0), fmu=fmu_file)
    with pytest.raises(ValueError, match=r"model_scales = \(\): 1 to 16 numbers"):
        calibrate_belt(None, model_scales=(), fmu=fmu_file)
    from cosim.cli import main
    with pytest.raises(SystemExit):
        main(["calibrate-belt", "--model-scales"])
