"""fmus/ThrowingRobot.ssp (cosim.ssp): valid SSP 1.0 holding the paper scenario, and the closed
loop it describes run by three SSP importers: OSP libcosim (libcosimpy), Ecos (ecospy) and
fmpy's SSP import. All three step the FMUs in parallel and exchange afterwards (Jacobi), so
with the paper's controller the torque arrives one sample late and the throw fails, as in
tests/test_closed_loop_fmus.py; the same failure in all three shows that each applied the SSP's
connections and parameter sets."""
import zipfile

import numpy as np
import pytest
from fmpy.ssp.ssd import find_components, read_ssd

from cosim.ssp import (CONTROLLER, PARAMETER_SET, PLANT, build_plant, build_ssp,
                       fmpy_parameter_set, paper_parameters)

STEPS = 200          # the SSP's default experiment: 1.2 s at 6 ms
# a parameter whose value in the set differs from the FMU's start value (the nominal model's
# estimate 0.8 M11 as a double, against the start value written with 15 digits): reading it back
# shows that an importer applied the set
PROBE = "phi1_M11_0"


def _probe_values(fmu):
    from fmpy import read_model_description
    start = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}[PROBE]
    want = paper_parameters()[0][PROBE]
    assert float(start) != want
    return want


@pytest.fixture(scope="module")
def ssp(fmu_file, tmp_path_factory):
    return build_ssp(tmp_path_factory.mktemp("ssp") / "ThrowingRobot.ssp",
                     controller_fmu=fmu_file, plant_fmu=build_plant())


def test_ssp_validates_against_the_ssp_schema_and_connects_name_to_name(ssp):
    """fmpy's reader validates SystemStructure.ssd and both .ssv files against the SSP 1.0
    schemas; the connections are the four sensors plant -> controller and tau1, tau2, release
    controller -> plant, each between connectors of the same name; the archive holds both FMUs."""
    ssd = read_ssd(str(ssp), validate=True)
    links = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections}
    want = {(PLANT, n, CONTROLLER, n) for n in ("theta1_m", "theta2_m", "omega1_m", "omega2_m")}
    want |= {(CONTROLLER, n, PLANT, n) for n in ("tau1", "tau2", "release")}
    assert links == want
    names = zipfile.ZipFile(ssp).namelist()
    assert {"SystemStructure.ssd", "resources/ThrowController.fmu", "resources/ThrowingArm.fmu",
            "resources/controller.ssv", "resources/plant.ssv"} <= set(names)


def test_the_parameter_sets_are_the_paper_scenario_exactly(ssp):
    """Each component's bound set is named 'paper' and holds, value for value (17 digits: the
    same doubles), what cosim.ssp.paper_parameters gives: the controller's parameters of the
    proposed preset and every plant parameter."""
    ctl, arm = paper_parameters()
    got = {}
    for comp in find_components(read_ssd(str(ssp), validate=True).system):
        (binding,) = comp.parameterBindings
        (values,) = binding.parameterValues
        assert values.name == PARAMETER_SET
        got[comp.name] = {p.name: p.value for p in values.parameters}
    convert = {float: float, int: int, bool: lambda s: s == "true"}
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
            probe = observer.last_real_values(idx[CONTROLLER], [ref[CONTROLLER][PROBE]])[0]
    c, p = (idx[CONTROLLER], ref[CONTROLLER]), (idx[PLANT], ref[PLANT])
    return dict(time_ns=ex.status().current_time, probe=probe, saturated=int(np.sum(sat)),
                sat_count=observer.last_integer_values(c[0], [c[1]["sat_count"]])[0],
                hit=observer.last_boolean_values(p[0], [p[1]["hit"]])[0],
                status=observer.last_integer_values(p[0], [p[1]["flight_status"]])[0],
                belt=observer.last_real_values(p[0], [p[1]["belt_stiffness_Nm_per_rad"]])[0])


def test_libcosim_runs_the_ssp_with_its_parameter_sets_and_shows_the_jacobi_failure(
        ssp, fmu_file):
    """libcosim 0.11.2 loads the SSP (default parameter set: the first bound set of each
    component), steps it at the default experiment's 6 ms for 1.2 s, and applies the paper set
    (PROBE reads back as the set's value). Measured: 182 of 200 samples saturated, the object
    flies away; bounds: at least 100 saturated, no hit."""
    pytest.importorskip("libcosimpy")
    r = _libcosim_run(ssp)
    assert r["time_ns"] == STEPS * 6_000_000
    assert r["probe"] == _probe_values(fmu_file) and r["belt"] == 400.0
    assert r["saturated"] == r["sat_count"] >= 100
    assert not r["hit"] and r["status"] in (3, 4)


def _ecos():
    try:
        import ecospy
    except OSError as exc:             # its native library needs libtbb12
        pytest.skip(f"ecospy cannot load its library ({exc}); apt-get install libtbb12")
    except ImportError:
        pytest.skip("ecospy is not installed (pip install ecospy)")
    return ecospy


def test_ecos_runs_the_ssp_with_the_named_parameter_set_and_shows_the_jacobi_failure(
        ssp, fmu_file):
    """Ecos (ecospy 0.7.2) loads the SSP; the set is applied only when named at init
    (`init(parameter_set="paper")`; without it PROBE keeps the FMU's start value). Measured: 182 of 200
    saturated, the object flies away; bounds as for libcosim."""
    ecospy = _ecos()
    sim = ecospy.EcosSimulation(ssp_path=str(ssp), step_size=0.006)
    try:
        assert sim.init(parameter_set=PARAMETER_SET)
        assert sim.get_real(f"{CONTROLLER}::{PROBE}") == _probe_values(fmu_file)
        sat = 0
        for _ in range(STEPS):
            sim.step()
            sat += sim.get_bool(f"{CONTROLLER}::saturated")
        assert sim.get_time() == pytest.approx(1.2, abs=1e-9)
        assert sat == sim.get_integer(f"{CONTROLLER}::sat_count") >= 100
        assert not sim.get_bool(f"{PLANT}::hit")
        assert sim.get_integer(f"{PLANT}::flight_status") in (3, 4)
    finally:
        sim.terminate()
        sim.free()


def test_fmpy_ssp_import_runs_with_the_explicit_parameter_set_and_shows_the_jacobi_failure(ssp):
    """fmpy's simulate_ssp applies only a parameter set passed to it, by '<component>.<name>'
    (cosim.ssp.fmpy_parameter_set builds it from the SSP); its connectors start at 0, so the first
    step differs from libcosim's. Measured: 191 of 200 saturated, the object flies away."""
    from fmpy.ssp.simulation import simulate_ssp
    ps = fmpy_parameter_set(ssp)
    assert {f"controller.{PROBE}", "plant.air_drag", "plant.encoder_counts_per_rev"} <= {
        p.name for p in ps.parameters}
    assert [p.value for p in ps.parameters if p.name == "plant.air_drag"] == [False]
    r = simulate_ssp(str(ssp), stop_time=1.2, step_size=0.006, parameter_set=ps)
    assert len(r) == STEPS
    assert int(np.sum(r[f"{CONTROLLER}.saturated"])) == r[f"{CONTROLLER}.sat_count"][-1] >= 100
    assert not r[f"{PLANT}.hit"][-1] and r[f"{PLANT}.flight_status"][-1] in (3, 4)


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
