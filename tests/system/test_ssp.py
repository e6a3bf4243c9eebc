"""fmus/ThrowingRobot.ssp (cosim.ssp): valid SSP 1.0 holding the paper scenario, and the closed
loop it describes run by three SSP importers: OSP libcosim (libcosimpy), Ecos (ecospy) and
fmpy's SSP import. All three step the FMUs in parallel and exchange afterwards (Jacobi), so the
torque arrives one sample late: the SSP's parameter set has output_delay = 1, with which the
controller (the project's defaults, cosim.ssp.PRESET) hits; an SSP built with output_delay = 0 shows the failure it fixes, as in
tests/system/test_two_fmus_closed_loop.py."""
import zipfile

import numpy as np
import pytest
from fmpy.ssp.ssd import find_components, read_ssd

from cosim.ssp import (CONTROLLER, PARAMETER_SET, PLANT, build_plant, build_ssp,
                       fmpy_parameter_set, scenario_parameters)
from two_fmus import run_loop

STEPS = 200          # the SSP's default experiment: 1.2 s at 6 ms
# a parameter whose value in the set differs from the FMU's start value: reading it back shows
# that an importer applied the set
PROBE = "output_delay"


def _probe_values(fmu):
    from fmpy import read_model_description
    start = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}[PROBE]
    assert int(start) == 0
    return 1


@pytest.fixture(scope="module")
def ssp(fmu_file, tmp_path_factory):
    return build_ssp(tmp_path_factory.mktemp("ssp") / "ThrowingRobot.ssp",
                     controller_fmu=fmu_file, plant_fmu=build_plant())


@pytest.fixture(scope="module")
def ssp_uncompensated(fmu_file, tmp_path_factory):
    return build_ssp(tmp_path_factory.mktemp("ssp0") / "ThrowingRobot.ssp", output_delay=0,
                     controller_fmu=fmu_file, plant_fmu=build_plant())


@pytest.fixture(scope="module")
def gauss_seidel(fmu_file):
    """The throw of the SSP's parameters in our (Gauss-Seidel) master, output_delay = 0."""
    ctl, arm = scenario_parameters()
    return run_loop(fmu_file, build_plant(), ctl, arm, "gauss-seidel")


def test_ssp_validates_against_the_ssp_schema_and_connects_name_to_name(ssp):
    """fmpy's reader validates SystemStructure.ssd and both .ssv files against the SSP 1.0
    schemas; the connections are the four sensors and the landing (target_error, hit: the
    controller's landing feedback) plant -> controller and tau1, tau2, release, release_delay
    controller -> plant, each between connectors of the same name; the archive holds both FMUs."""
    ssd = read_ssd(str(ssp), validate=True)
    links = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections}
    want = {(PLANT, n, CONTROLLER, n) for n in ("theta1_m", "theta2_m", "omega1_m", "omega2_m",
                                                "target_error", "hit")}
    want |= {(CONTROLLER, n, PLANT, n) for n in ("tau1", "tau2", "release", "release_delay")}
    assert links == want
    names = zipfile.ZipFile(ssp).namelist()
    assert {"SystemStructure.ssd", "resources/ThrowController.fmu", "resources/ThrowingArm.fmu",
            "resources/controller.ssv", "resources/plant.ssv"} <= set(names)


def test_the_parameter_sets_are_the_paper_scenario_exactly(ssp):
    """Each component's bound set is named 'paper_scenario' and holds, value for value (17 digits:
    the same doubles), what cosim.ssp.scenario_parameters gives: the controller's parameters of
    the SSP's preset with output_delay = 1 (and belt_identify = 0, which it needs), and every plant
    parameter."""
    ctl, arm = scenario_parameters()
    got = {}
    for comp in find_components(read_ssd(str(ssp), validate=True).system):
        (binding,) = comp.parameterBindings
        (values,) = binding.parameterValues
        assert values.name == PARAMETER_SET
        got[comp.name] = {p.name: p.value for p in values.parameters}
    convert = {float: float, int: int, bool: lambda s: s == "true"}
    ctl = {**ctl, "output_delay": 1, "belt_identify": 0}   # the bank is not offered with output_delay 1
    for name, want in ((CONTROLLER, ctl), (PLANT, arm)):
        assert set(got[name]) == set(want)
        for key, value in want.items():
            assert convert[type(value)](got[name][key]) == value, (name, key)
    assert ctl["mode"] == 2


def test_build_refuses_a_parameter_the_fmu_does_not_have(fmu_file, tmp_path):
    with pytest.raises(ValueError, match="KD3 is not a parameter of ThrowController.fmu"):
        build_ssp(tmp_path / "x.ssp", controller_fmu=fmu_file, plant_fmu=build_plant(),
                  controller_overrides={"KD3": 1.0})
    assert list(tmp_path.iterdir()) == []


# --- the importers ------------------------------------------------------------------------------
def _libcosim_run(ssp, steps=STEPS):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    assert ex.add_observer(observer)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    ref = {k: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for k, i in idx.items()}
    sat, probe = [], None
    for _ in range(steps):
        assert ex.step()
        sat.append(observer.last_boolean_values(idx[CONTROLLER], [ref[CONTROLLER]["saturated"]])[0])
        if probe is None:
            probe = observer.last_integer_values(idx[CONTROLLER], [ref[CONTROLLER][PROBE]])[0]
    c, p = (idx[CONTROLLER], ref[CONTROLLER]), (idx[PLANT], ref[PLANT])
    return dict(time_ns=ex.status().current_time, probe=probe, saturated=int(np.sum(sat)),
                sat_count=observer.last_integer_values(c[0], [c[1]["sat_count"]])[0],
                hit=observer.last_boolean_values(p[0], [p[1]["hit"]])[0],
                error=observer.last_real_values(p[0], [p[1]["target_error"]])[0],
                status=observer.last_integer_values(p[0], [p[1]["flight_status"]])[0],
                belt=observer.last_real_values(p[0], [p[1]["belt_stiffness_Nm_per_rad"]])[0])


def test_libcosim_runs_the_ssp_and_hits_within_2_cm_of_the_gauss_seidel_throw(
        ssp, fmu_file, gauss_seidel):
    """libcosim 0.11.2 loads the SSP (default parameter set: the first bound set of each
    component, so output_delay = 1 reads back), steps it at the default experiment's 6 ms for
    1.2 s. Measured: no saturated sample, hit, e = -0.0252 m against the Gauss-Seidel throw's
    -0.0275 m. Bounds: no saturation, |e - e_GS| <= 1 cm."""
    pytest.importorskip("libcosimpy")
    r = _libcosim_run(ssp)
    assert r["time_ns"] == STEPS * 6_000_000
    assert r["probe"] == _probe_values(fmu_file) and r["belt"] == 400.0
    assert r["saturated"] == r["sat_count"] == 0
    assert r["hit"] and abs(r["error"] - gauss_seidel.target_error) <= 0.01


def test_libcosim_without_the_compensation_shows_the_failure_it_fixes(ssp_uncompensated):
    """The same SSP with output_delay = 0: the torque one sample late makes the controller
    unstable. Measured: 109 of 200 samples saturated, the object crosses the target plane 0.85 m
    above the mark; bounds: at least 100 saturated, no hit within 0.5 m of the mark."""
    pytest.importorskip("libcosimpy")
    r = _libcosim_run(ssp_uncompensated)
    assert r["probe"] == 0
    assert r["saturated"] == r["sat_count"] >= 100
    assert not r["hit"] or abs(r["error"]) > 0.5


def _ecos():
    try:
        import ecospy
    except OSError as exc:             # its native library needs libtbb12
        pytest.skip(f"ecospy cannot load its library ({exc}); apt-get install libtbb12")
    except ImportError:
        pytest.skip("ecospy is not installed (pip install ecospy)")
    return ecospy


@pytest.mark.parametrize("compensated", [True, False])
def test_ecos_runs_the_ssp_with_the_named_parameter_set(ssp, ssp_uncompensated, fmu_file,
                                                        gauss_seidel, compensated):
    """Ecos (ecospy 0.7.2) loads the SSP; the set is applied only when named at init
    (`init(parameter_set="paper_scenario")`; without it output_delay keeps the FMU's 0). Measured as in
    libcosim: with the set, no saturation and e = -0.0252 m; with output_delay = 0, 109 of 200
    saturated and the object 0.85 m above the mark."""
    ecospy = _ecos()
    sim = ecospy.EcosSimulation(ssp_path=str(ssp if compensated else ssp_uncompensated),
                                step_size=0.006)
    try:
        assert sim.init(parameter_set=PARAMETER_SET)
        assert sim.get_integer(f"{CONTROLLER}::{PROBE}") == (_probe_values(fmu_file)
                                                           if compensated else 0)
        sat = 0
        for _ in range(STEPS):
            sim.step()
            sat += sim.get_bool(f"{CONTROLLER}::saturated")
        assert sim.get_time() == pytest.approx(1.2, abs=1e-9)
        assert sat == sim.get_integer(f"{CONTROLLER}::sat_count")
        if compensated:
            assert sat == 0 and sim.get_bool(f"{PLANT}::hit")
            assert abs(sim.get_real(f"{PLANT}::target_error") - gauss_seidel.target_error) <= 0.01
        else:
            assert sat >= 100
            assert (not sim.get_bool(f"{PLANT}::hit")
                    or abs(sim.get_real(f"{PLANT}::target_error")) > 0.5)
    finally:
        sim.terminate()
        sim.free()


def test_fmpy_ssp_import_runs_with_the_explicit_parameter_set_and_starts_from_zeros(
        ssp, fmu_file):
    """fmpy's simulate_ssp applies only a parameter set passed to it, by '<component>.<name>'
    (cosim.ssp.fmpy_parameter_set builds it from the SSP). Its connections start at 0: at the
    first step the controller sees zero encoders (the belt observer starts 4.4 mrad off, the
    preload twist) and the plant gets 0 N m. Measured: no saturated sample, a hit at
    e = -0.0262 m (libcosim -0.0252 m). The run equals tests/helpers/two_fmus.py's Jacobi loop
    with zero_start (same saturation count, target error to 1e-12), so the difference to libcosim
    is that start, nothing else. The plant's target_error and hit reach the controller: one step
    after the crossing it learns from the landing, once (landing_residual = target_error -
    e_y_pred)."""
    from fmpy.ssp.simulation import simulate_ssp
    ps = fmpy_parameter_set(ssp)
    assert {f"controller.{PROBE}", "plant.air_drag", "plant.encoder_counts_per_rev"} <= {
        p.name for p in ps.parameters}
    assert [p.value for p in ps.parameters if p.name == "plant.air_drag"] == [False]
    assert [p.value for p in ps.parameters if p.name == f"controller.{PROBE}"] == [1]
    r = simulate_ssp(str(ssp), stop_time=1.2, step_size=0.006, parameter_set=ps)
    assert len(r) == STEPS
    n_sat = int(np.sum(r[f"{CONTROLLER}.saturated"]))
    assert n_sat == r[f"{CONTROLLER}.sat_count"][-1]
    ctl, arm = scenario_parameters()
    emulated = run_loop(fmu_file, build_plant(), {**ctl, "output_delay": 1}, arm, "jacobi",
                        zero_start=True, stop_at_outcome=False, t_max=1.2)
    assert n_sat == emulated.saturated_samples
    assert r[f"{PLANT}.hit"][-1] and emulated.hit
    assert abs(r[f"{PLANT}.target_error"][-1] - emulated.target_error) <= 1e-12
    # the landing reaches the controller through the connections: it learnt from it, once
    assert r[f"{CONTROLLER}.landing_updated"][-1] and r[f"{CONTROLLER}.landing_count"][-1] == 1
    assert r[f"{CONTROLLER}.landing_residual"][-1] == \
        r[f"{PLANT}.target_error"][-1] - r[f"{CONTROLLER}.e_y_pred"][-1]
    assert not r[f"{CONTROLLER}.landing_updated"][int(np.argmax(r[f"{PLANT}.hit"]))]


def test_cosim_build_writes_both_fmus_and_the_ssp(capsys):
    """`cosim build` (no --out) builds the controller FMUs, the plant FMU and the SSP; the SSP
    it wrote validates and packs the FMI 2 controller (libcosim loads FMI 1 and 2 only)."""
    from cosim.cli import main
    from cosim.ssp import plant_fmu_path, ssp_path
    assert main(["build"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed[-2:] == [str(plant_fmu_path()), str(ssp_path())]
    ssd = read_ssd(str(ssp_path()), validate=True)
    assert {c.source for c in find_components(ssd.system)} == {
        "resources/ThrowController.fmu", "resources/ThrowingArm.fmu"}
    with zipfile.ZipFile(ssp_path()) as zf, zipfile.ZipFile(
            zf.open("resources/ThrowController.fmu")) as fmu:
        assert b'fmiVersion="2.0"' in fmu.read("modelDescription.xml")
