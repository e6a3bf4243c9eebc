"""The closed loop as an SSP 1.0 system: fmus/ThrowingRobot.ssp, built by `cosim build`.

    from cosim.ssp import build_ssp
    path = build_ssp()            # fmus/ThrowingRobot.ssp from fmus/ThrowController.fmu + ThrowingArm.fmu

The archive holds `SystemStructure.ssd` (the two components, their connectors and connections,
a default experiment with OSP's fixed-step annotation), the FMUs in `resources/` and one
parameter-value file per component in `resources/` (`controller.ssv`, `plant.ssv`), bound to its
component, both parameter sets named `paper_scenario`: the paper scenario as cosim.scenario states it
(the project's controller with its defaults, preset "proposed": the paper's facts, design and
the nominal model's initial estimates; every plant parameter) and `output_delay = 1`, since every master that reads an SSP
steps the FMUs in parallel (the controller's outputs take effect one sample later).
Connections are made name to name: every output of one FMU that has an input of the
same name in the other (plant `theta1_m` ... `omega2_m` and the landing `target_error`, `hit` ->
controller, controller `tau1`, `tau2`, `release`, `release_delay` -> plant). The controller learns
from the landing of the run's throw (docs/design.md section 10); a master carries what it learnt
to the next run (the outputs `landing_*` into the parameters `landing_*_0`, docs/other-tools.md).
docs/other-tools.md says how libcosim, Ecos and fmpy load it.
"""
from __future__ import annotations

import math
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from cosim.fmus import fmu_dir

SSP_NAME = "ThrowingRobot"
CONTROLLER, PLANT = "controller", "plant"
PARAMETER_SET = "paper_scenario"
PRESET = "proposed"                     # the controller of the set (cosim.presets): the
                                        # project's defaults; the paper's own law and forward
                                        # search ("paper") with output_delay = 1 land 7 of the 10
                                        # disturbed throws > 5 cm from the Gauss-Seidel ones
                                        # (tests/system/test_two_fmus_closed_loop.py)
PARALLEL_OUTPUT_DELAY = 1               # a Jacobi master applies an output one sample late
STOP_TIME_S = 1.2                       # the default experiment: a throw and its flight (t_t = 0.8 s)
FMU_MIME = "application/x-fmu-sharedlibrary"

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

# outputs declared as connectors although nothing consumes them: what a user of the SSP observes
OBSERVED = {CONTROLLER: ("saturated", "sat_count", "t_release", "e_y_pred", "stage", "e_y_pred_sd",
                         "trust_flags", "landing_residual", "landing_updated", "landing_bias",
                         "landing_bias_sd", "landing_scatter", "landing_contradicted",
                         "landing_last_residual", "landing_count"),
            PLANT: ("theta1", "theta2", "object_x", "object_y", "hit", "target_error",
                    "flight_status")}

# SI base-unit exponents of the connector units (SSP declares a unit before it is used)
UNIT_BASES = {"rad": {"rad": "1"}, "rad/s": {"rad": "1", "s": "-1"}, "s": {"s": "1"},
              "m": {"m": "1"}, "m/s": {"m": "1", "s": "-1"},
              "N.m": {"kg": "1", "m": "2", "s": "-2"}}

SSP_TYPES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
             "Boolean": "Boolean"}


def ssp_path() -> Path:
    """Where `cosim build` writes the SSP (beside the controller FMUs, cosim.fmus.fmu_dir)."""
    return fmu_dir() / f"{SSP_NAME}.ssp"


def plant_fmu_path() -> Path:
    """Where `cosim build` writes the plant FMU (beside the controller FMUs)."""
    return fmu_dir() / "ThrowingArm.fmu"


def build_plant(force: bool = False, out: Path | None = None) -> Path:
    """An up-to-date plant FMU (plant.fmu.build_plant_fmu), rebuilt when missing or older than a
    file of the plant package (its Python files and the loader's C source)."""
    from plant.fmu import PACKAGE_DIR, build_plant_fmu
    path = Path(out or plant_fmu_path())
    sources = [p for p in PACKAGE_DIR.iterdir() if p.suffix in (".py", ".c")]
    stale = not path.is_file() or any(p.stat().st_mtime > path.stat().st_mtime for p in sources)
    if force or stale:
        build_plant_fmu(path)
    return path


@dataclass(frozen=True)
class Component:
    """One element of the system: its name in the SSD, its FMU file and its parameter values
    (FMU variable name -> value)."""
    name: str
    fmu: Path
    parameters: dict

    @property
    def source(self) -> str:
        return f"resources/{self.fmu.name}"

    @property
    def ssv(self) -> str:
        return f"resources/{self.name}.ssv"


def _variables(fmu: Path) -> dict:
    from fmpy import read_model_description
    return {v.name: v for v in read_model_description(str(fmu)).modelVariables}


def scenario_parameters(scenario=None, controller: str = PRESET) -> tuple[dict, dict]:
    """(controller parameters, plant parameters) of the paper scenario: the controller's as a
    master sets them for a throw of that preset (cosim.scenario.Scenario.controller_parameters:
    facts, initial estimates of the nominal model, design, t_c on the sample grid), the plant's
    every PlantConfig field of the scenario's plant and its start pose."""
    import dataclasses
    from cosim.presets import PRESETS
    from cosim.scenario import load_scenario
    scenario = scenario or load_scenario()
    if controller not in PRESETS:
        raise ValueError(f"controller = {controller!r}; allowed: {', '.join(PRESETS)}")
    ctl = scenario.controller_parameters(PRESETS[controller])
    plant = dataclasses.asdict(scenario.plant)
    plant["theta1_0"], plant["theta2_0"] = scenario.start_pose
    return ctl, plant


def name_to_name_connections(a: Component, b: Component) -> list[tuple[str, str, str, str]]:
    """(startElement, startConnector, endElement, endConnector) for every output of one
    component that has an input of the same name in the other."""
    va, vb = _variables(a.fmu), _variables(b.fmu)
    found = []
    for (src, vs), (dst, vd) in (((a, va), (b, vb)), ((b, vb), (a, va))):
        for name, v in vs.items():
            if v.causality == "output" and name in vd and vd[name].causality == "input":
                found.append((src.name, name, dst.name, name))
    return found


def _format(value, ssp_type: str, where: str) -> str:
    if ssp_type == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"{where} = {value!r} must be a bool (a Boolean parameter)")
        return "true" if value else "false"
    if ssp_type == "Integer":
        if isinstance(value, bool) or not isinstance(value, int) or not -2**31 <= value < 2**31:
            raise ValueError(f"{where} = {value!r} must be an integer in [-2^31, 2^31)")
        return str(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} = {value!r} must be a finite number")
    return repr(float(value))


def parameter_values_xml(component: Component) -> bytes:
    """The component's parameter set as an SSV document (values in the FMU's own units); every
    name must be a parameter of its FMU (ValueError naming the ones that are not)."""
    variables = _variables(component.fmu)
    unknown = [n for n in component.parameters
               if n not in variables or variables[n].causality != "parameter"]
    if unknown:
        raise ValueError(f"SSP parameter set of '{component.name}': {', '.join(unknown)} "
                         f"{'is not a parameter' if len(unknown) == 1 else 'are not parameters'} "
                         f"of {component.fmu.name}")
    root = ET.Element(f"{{{NS['ssv']}}}ParameterSet", version="1.0", name=PARAMETER_SET)
    params = ET.SubElement(root, f"{{{NS['ssv']}}}Parameters")
    for name, value in component.parameters.items():
        ssp_type = SSP_TYPES[variables[name].type]
        p = ET.SubElement(params, f"{{{NS['ssv']}}}Parameter", name=name)
        ET.SubElement(p, f"{{{NS['ssv']}}}{ssp_type}",
                      value=_format(value, ssp_type, f"{component.name}.{name}"))
    return _xml_bytes(root)


def _connectors(component: Component, names: list[str], variables: dict, parent) -> set[str]:
    """Add the component's connectors; returns the units they use."""
    units = set()
    box = ET.SubElement(parent, f"{{{NS['ssd']}}}Connectors")
    for name in names:
        v = variables[name]
        c = ET.SubElement(box, f"{{{NS['ssd']}}}Connector", name=name, kind=v.causality)
        attrs = {}
        if SSP_TYPES[v.type] == "Real" and v.unit in UNIT_BASES:
            attrs["unit"] = v.unit
            units.add(v.unit)
        ET.SubElement(c, f"{{{NS['ssc']}}}{SSP_TYPES[v.type]}", attrs)
    return units


def system_structure_xml(components: list[Component], connections, step_size_s: float,
                         stop_time_s: float) -> bytes:
    """SystemStructure.ssd of the components, their connectors (the connected variables and
    OBSERVED), the connections and the default experiment."""
    ssd = f"{{{NS['ssd']}}}"
    root = ET.Element(f"{ssd}SystemStructureDescription", version="1.0", name=SSP_NAME,
                      generationTool="cosim.ssp")
    system = ET.SubElement(root, f"{ssd}System", name=SSP_NAME, description=(
        "Throwing robot: the controller FMU and the arm FMU, connected name to name; both "
        "parameter sets 'paper_scenario' are the paper scenario, with the controller's "
        "output_delay = 1 for a master that steps the FMUs in parallel. The arm FMU runs its "
        "Python code in the host's interpreter or in one it starts (numpy and exudyn installed)."))
    elements = ET.SubElement(system, f"{ssd}Elements")
    units: set[str] = set()
    for comp in components:
        variables = _variables(comp.fmu)
        el = ET.SubElement(elements, f"{ssd}Component", name=comp.name, type=FMU_MIME,
                           source=comp.source)
        used = [c[1] for c in connections if c[0] == comp.name]
        used += [c[3] for c in connections if c[2] == comp.name]
        used += [n for n in OBSERVED.get(comp.name, ()) if n in variables and n not in used]
        units |= _connectors(comp, used, variables, el)
        bindings = ET.SubElement(el, f"{ssd}ParameterBindings")
        ET.SubElement(bindings, f"{ssd}ParameterBinding", source=comp.ssv)
    conns = ET.SubElement(system, f"{ssd}Connections")
    for start_el, start_c, end_el, end_c in connections:
        ET.SubElement(conns, f"{ssd}Connection", startElement=start_el, startConnector=start_c,
                      endElement=end_el, endConnector=end_c)
    unit_box = ET.SubElement(root, f"{ssd}Units")
    for name in sorted(units):
        u = ET.SubElement(unit_box, f"{{{NS['ssc']}}}Unit", name=name)
        ET.SubElement(u, f"{{{NS['ssc']}}}BaseUnit", UNIT_BASES[name])
    exp = ET.SubElement(root, f"{ssd}DefaultExperiment", startTime="0.0",
                        stopTime=repr(float(stop_time_s)))
    ann = ET.SubElement(ET.SubElement(exp, f"{ssd}Annotations"), f"{{{NS['ssc']}}}Annotation",
                        type="com.opensimulationplatform")
    algo = ET.SubElement(ann, f"{{{NS['osp']}}}Algorithm")
    ET.SubElement(algo, f"{{{NS['osp']}}}FixedStepAlgorithm", baseStepSize=repr(float(step_size_s)))
    return _xml_bytes(root)


def _xml_bytes(root) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def build_ssp(out: Path | None = None, *, controller_fmu: Path | None = None,
              plant_fmu: Path | None = None, scenario=None, controller: str = PRESET,
              output_delay: int = PARALLEL_OUTPUT_DELAY, controller_overrides: dict | None = None,
              stop_time_s: float = STOP_TIME_S, force: bool = False) -> Path:
    """Write the SSP of the closed loop to `out` (default fmus/ThrowingRobot.ssp), atomically.

    controller_fmu / plant_fmu: the FMUs to pack (default: the FMI 2 controller and the plant,
    built first if missing or stale); scenario: a cosim.scenario.Scenario (default: the paper
    scenario); controller: the preset whose parameters the set holds; output_delay: the
    controller's output_delay in the set (1: the SSP masters' parallel stepping; 0 shows what
    they do to the uncompensated controller); controller_overrides: further controller
    parameters on top. Returns the path."""
    if output_delay not in (0, 1) or isinstance(output_delay, bool):
        raise ValueError(f"build_ssp: output_delay = {output_delay!r}; allowed: 0 or 1 (samples)")
    from cosim.fmus import build_fmu
    if not (isinstance(stop_time_s, (int, float)) and 0.0 < stop_time_s <= 60.0):
        raise ValueError(f"stop_time_s = {stop_time_s!r} must be in (0, 60] s")
    out = Path(out or ssp_path())
    if out.suffix != ".ssp":
        raise ValueError(f"build_ssp: out = {str(out)!r} must be a path ending in .ssp")
    ctl_fmu = Path(controller_fmu or build_fmu(force=force, fmi_version=2))
    arm_fmu = Path(plant_fmu or build_plant(force=force))
    for what, p in (("controller_fmu", ctl_fmu), ("plant_fmu", arm_fmu)):
        if not p.is_file():
            raise FileNotFoundError(f"build_ssp: {what} {p} does not exist (run `cosim build`)")
    ctl_params, plant_params = scenario_parameters(scenario, controller)
    ctl_params["output_delay"] = output_delay
    if output_delay == 1:      # the bank is not offered there (the FMU would warn of it)
        ctl_params["belt_identify"] = 0
    ctl_params.update(controller_overrides or {})
    components = [Component(CONTROLLER, ctl_fmu, ctl_params), Component(PLANT, arm_fmu, plant_params)]
    connections = name_to_name_connections(components[1], components[0])
    ssd = system_structure_xml(components, connections, float(ctl_params["Ts"]), stop_time_s)
    ssvs = {c.ssv: parameter_values_xml(c) for c in components}
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp's 0600 would hide the SSP from other users
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd)
            for name, data in ssvs.items():
                zf.writestr(name, data)
            for c in components:
                zf.write(c.fmu, c.source)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def fmpy_parameter_set(ssp: Path):
    """The SSP's component parameter sets as one fmpy ParameterSet with names
    '<component>.<variable>' and values of Python types, for
    `fmpy.ssp.simulation.simulate_ssp(ssp, parameter_set=...)`: fmpy's SSP import reads the
    bindings but applies only a set passed explicitly, by prefixed name, and it sets a Boolean
    as `value != 0.0`, which is true for the string 'false'."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd
    ssd = read_ssd(str(ssp), validate=True)
    merged = ParameterSet(name=PARAMETER_SET)
    convert = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}
    for comp in find_components(ssd.system):
        for binding in comp.parameterBindings:
            for values in binding.parameterValues:
                for p in values.parameters:
                    merged.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type,
                                                       value=convert[p.type](p.value)))
    return merged
