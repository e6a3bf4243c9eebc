"""The throwing arm as an FMI 2.0 co-simulation FMU (pythonfmu): ThrowingArm wraps plant.ArmPlant.

Built by plant.fmu.build_plant_fmu; the FMU carries this file, the plant package and pythonfmu's
Python files in its resources, so its host needs only Python with numpy and exudyn installed. Its
binary is a loader (plant/fmu_shim.c) in front of pythonfmu's: it runs this slave in the host's
interpreter when the host runs Python (fmpy, libcosimpy, ecospy), else it starts one itself (the
active venv, THROWING_ARM_PYTHON or the interpreter the FMU was built with). Interface and host
requirements: plant/README.md, "The plant as an FMU".

Statuses: a refused doStep logs the reason as a warning and returns fmi2Discard; a refused call
(bad parameters at exitInitializationMode, doStep without a plant) logs it as an error, which the
loader turns into fmi2Error (pythonfmu alone knows only fmi2OK, fmi2Discard and, for an exception,
fmi2Fatal).
"""

from __future__ import annotations

import dataclasses
import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from plant import ArmPlant, ConfigError, PlantConfig, PlantError
from plant.config import PLANT_RANGES, field_docs

#: flight_status output: FlightResult.status as an Integer
FLIGHT_STATUS_CODES = {"held": 0, "pending": 1, "hit": 2, "landed": 3, "away": 4, "timeout": 5}

FMI_INT_MAX = 2**31 - 1

#: the default experiment: one sample period per step, a throw (0.8 s) and its flight
DEFAULT_STEP_S = PlantConfig().sample_period_s
DEFAULT_STOP_S = 1.2

#: the loader's variable naming a Python for hosts that do not run one (plant/fmu_shim.c)
PYTHON_VARIABLE = "THROWING_ARM_PYTHON"

#: unit of each PlantConfig field, from the suffix of its name
_UNIT_SUFFIXES = (("_Nms_per_rad", "N.m.s/rad"), ("_Nm_per_rad", "N.m/rad"), ("_Nm", "N.m"),
                  ("_rad_per_s", "rad/s"), ("_kgm2", "kg.m2"), ("_kg_per_m3", "kg/m3"),
                  ("_m_per_s2", "m/s2"), ("_kg", "kg"), ("_rad", "rad"), ("_m", "m"),
                  ("_s", "s"))

_DESCRIPTION = (
    "2-DOF throwing arm in Exudyn (timing belt at the elbow, friction, motor encoders, the thrown "
    "object) wrapping plant.ArmPlant. Host requirement: Linux x86-64 with Python 3 (3.11 tested) "
    "and numpy and exudyn installed; the plant package and pythonfmu travel in resources/. A host "
    "that runs Python (fmpy, libcosimpy, ecospy) runs the plant in its own interpreter; any other "
    "host (C tools) gets one started by the FMU's binary: " + PYTHON_VARIABLE + " (a Python "
    "executable) if set, else the active virtual environment (VIRTUAL_ENV), else the interpreter "
    "the FMU was built with (resources/python_host.txt); it needs a shared libpython. doStep(t, h) "
    "needs t = the plant's time and any h in (0, 60] s: a multiple of the internal step (chosen by "
    "the plant, 1.2 ms for the defaults) is taken with it, any other h in equal internal steps "
    "h/n no longer than it. A refused doStep (t not the plant's time, a non-finite torque, a bad "
    "release_delay, a runaway state) returns fmi2Discard and logs why as a warning. Invalid "
    "parameters give fmi2Error at exitInitializationMode, with every problem (field, value, "
    "allowed range) in the log. flight_status: 0 held, 1 pending, 2 hit, 3 landed, 4 away, "
    "5 timeout.")


def _unit(name: str) -> str | None:
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return None


class ThrowingArm(Fmi2Slave):

    author = "throwing-robot project"
    description = _DESCRIPTION
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=DEFAULT_STOP_S,
                                           step_size=DEFAULT_STEP_S)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "ThrowingArm"
        self._meta: dict[str, dict] = {}
        self._plant: ArmPlant | None = None
        self._failed: str | None = None
        self._refused: str | None = None      # why exitInitializationMode refused the parameters
        self._register_parameters()
        self._register_io()

    # --- variables ----------------------------------------------------------------------------
    def _add(self, var, unit=None, lo=None, hi=None):
        self.register_variable(var)
        self._meta[var.name] = {k: v for k, v in (("unit", unit), ("min", lo), ("max", hi))
                                if v is not None}

    def _register_parameters(self):
        for f in dataclasses.fields(PlantConfig):
            default = f.default
            setattr(self, f.name, default)
            kind = f.type if isinstance(f.type, str) else f.type.__name__
            rng = PLANT_RANGES.get(f.name)
            common = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            if kind == "bool":
                self._add(Boolean(f.name, start=default, **common))
            elif kind == "int":
                self._add(Integer(f.name, start=default, **common),
                          lo=int(rng.lo), hi=int(min(rng.hi, FMI_INT_MAX)))
            else:
                self._add(Real(f.name, start=default, **common), unit=_unit(f.name),
                          lo=float(rng.lo), hi=float(rng.hi))
        for name, what in (("theta1_0", "Initial absolute angle of link 1"),
                           ("theta2_0", "Initial absolute angle of link 2")):
            setattr(self, name, 0.0)
            self._add(Real(name, start=0.0, causality=Fmi2Causality.parameter,
                           variability=Fmi2Variability.fixed, description=what + " (at rest)"),
                      unit="rad", lo=-100.0, hi=100.0)
        self.preload_belt = True
        self._add(Boolean("preload_belt", start=True, causality=Fmi2Causality.parameter,
                          variability=Fmi2Variability.fixed,
                          description="Start with the belt carrying link 2's static load"))

    def _register_io(self):
        self.tau1 = self.tau2 = 0.0
        self.release = False
        self.release_delay = 0.0
        for name, what in (("tau1", "Torque of motor 1"), ("tau2", "Torque of motor 2")):
            self._add(Real(name, start=0.0, causality=Fmi2Causality.input,
                           variability=Fmi2Variability.continuous, description=what), unit="N.m")
        self._add(Boolean("release", start=False, causality=Fmi2Causality.input,
                          variability=Fmi2Variability.discrete,
                          description="Release command; the first true one counts"))
        self._add(Real("release_delay", start=0.0, causality=Fmi2Causality.input,
                       variability=Fmi2Variability.discrete,
                       description="Time after the current one at which the hand opens, in "
                                   "[0, h)"), unit="s", lo=0.0)
        outputs = (("theta1_m", "rad", "Encoder angle of motor 1"),
                   ("theta2_m", "rad", "Encoder angle of motor 2 (rotor, not link 2)"),
                   ("omega1_m", "rad/s", "Drive rate of motor 1"),
                   ("omega2_m", "rad/s", "Drive rate of motor 2"),
                   ("theta1", "rad", "True absolute angle of link 1"),
                   ("theta2", "rad", "True absolute angle of link 2"),
                   ("omega1", "rad/s", "True rate of link 1"),
                   ("omega2", "rad/s", "True rate of link 2"),
                   ("object_x", "m", "Object position x (the hand's while held)"),
                   ("object_y", "m", "Object position y"),
                   ("object_xdot", "m/s", "Object velocity x"),
                   ("object_ydot", "m/s", "Object velocity y"),
                   ("target_error", "m", "y_e - y_hit once hit, else 0"))
        for name, unit, what in outputs:
            setattr(self, name, 0.0)
            self._add(Real(name, start=0.0, causality=Fmi2Causality.output,
                           variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact,
                           description=what), unit=unit)
        self.hit = False
        self._add(Boolean("hit", start=False, causality=Fmi2Causality.output,
                          variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact,
                          description="The object crossed the target plane x = target_x_m"))
        self.flight_status = 0
        self._add(Integer("flight_status", start=0, causality=Fmi2Causality.output,
                          variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact,
                          description="0 held, 1 pending, 2 hit, 3 landed, 4 away, 5 timeout"))

    def to_xml(self, model_options=dict()):
        """pythonfmu's model description plus units (declared in UnitDefinitions), min, max and
        start values that read back as the same doubles."""
        from xml.etree.ElementTree import Element, SubElement
        root = super().to_xml(model_options)
        docs = field_docs()
        units = set()
        for sv in root.iter("ScalarVariable"):
            meta = self._meta.get(sv.get("name"), {})
            if sv.get("name") in docs:
                sv.set("description", docs[sv.get("name")])
            typ = next(iter(sv))
            if typ.tag == "Real" and typ.get("start") is not None:
                # pythonfmu writes 16 digits; 17 (repr) read back as the same double
                typ.set("start", repr(float(self.get_real([int(sv.get("valueReference"))])[0])))
            for key in ("unit", "min", "max"):
                if key in meta:
                    value = meta[key]
                    typ.set(key, str(value) if isinstance(value, (str, int)) else repr(float(value)))
            units.add(meta.get("unit"))
        defs = Element("UnitDefinitions")
        for u in sorted(x for x in units if x):
            SubElement(defs, "Unit", {"name": u})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
        return root

    # --- life cycle ---------------------------------------------------------------------------
    def exit_initialization_mode(self):
        table = {f.name: getattr(self, f.name) for f in dataclasses.fields(PlantConfig)}
        try:
            config = PlantConfig.from_dict(table)
            q0 = (float(self.theta1_0), float(self.theta2_0))
            if not all(math.isfinite(a) and abs(a) <= 100.0 for a in q0):
                raise ConfigError([f"ThrowingArm.theta1_0, theta2_0 = {q0!r} rad are invalid; "
                                   f"allowed: finite, within [-100, 100] rad"])
            plant = ArmPlant(config)
            plant.reset(q0=q0, preload_belt=bool(self.preload_belt))
        except ConfigError as exc:
            # an error in the log, no exception: the loader returns fmi2Error (an exception
            # would be pythonfmu's fmi2Fatal)
            self._refused = "; ".join(exc.errors)
            self._error(f"ThrowingArm parameters: {self._refused}")
            return
        self._refused = None
        self._plant = plant
        self._outputs()
        self.log(f"ThrowingArm numerics: {plant.numerics.describe()}", Fmi2Status.ok)

    def do_step(self, current_time: float, step_size: float) -> bool:
        plant = self._plant
        if plant is None:
            self._error("ThrowingArm: doStep without a plant: "
                        + (f"exitInitializationMode refused the parameters ({self._refused})"
                           if self._refused else "call exitInitializationMode first"))
            return False
        if self._failed is not None:
            return self._refuse(f"the plant failed earlier ({self._failed}); reset the FMU")
        if abs(current_time - plant.t) > 1e-9 * max(1.0, abs(plant.t)):
            return self._refuse(f"doStep at t = {current_time!r} s, but the plant is at "
                                f"{plant.t!r} s; allowed: the end of the previous step")
        try:
            plant.advance((self.tau1, self.tau2), h=step_size, release=bool(self.release),
                          release_delay=self.release_delay)
        except PlantError as exc:
            self._failed = str(exc)
            return self._refuse(str(exc))
        except ValueError as exc:
            return self._refuse(str(exc))
        self._outputs()
        return True

    def _refuse(self, why: str) -> bool:
        """fmi2Discard with the reason in the log as a warning (logStatusWarning)."""
        self.log(f"ThrowingArm: {why}", Fmi2Status.warning, "logStatusWarning")
        return False

    def _error(self, message: str) -> None:
        """An error in the log (logStatusError): the loader returns fmi2Error for the call."""
        self.log(message, Fmi2Status.error, "logStatusError")

    def _outputs(self):
        plant = self._plant
        self.theta1_m, self.theta2_m, self.omega1_m, self.omega2_m = plant.sensors()
        s = plant.state()
        self.theta1, self.theta2, self.omega1, self.omega2 = s.theta1, s.theta2, s.omega1, s.omega2
        self.object_x, self.object_y = s.object_x, s.object_y
        self.object_xdot, self.object_ydot = s.object_xdot, s.object_ydot
        r = plant.flight_result()
        self.hit = r.hit
        self.target_error = r.target_error if r.hit else 0.0
        self.flight_status = FLIGHT_STATUS_CODES[r.status]
