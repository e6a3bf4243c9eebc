"""The co-simulation master: steps the controller FMU and the Exudyn plant at the sample period.

Call order per sample k (t_k = k * Ts), see docs/design.md section 1:

1. ``plant.sensors()``                      measured motor angles and rates at t_k
2. ``setReal(theta1_m, theta2_m, omega1_m, omega2_m[, theta2_l])``
3. ``doStep(t_k, Ts)``                      the controller samples them and computes sample k
4. ``getReal(tau1, tau2[, release_delay])``, ``getBoolean(release)``
5. ``plant.step(tau, release, Ts, release_delay)``   torque held over [t_k, t_k+1); the hand is
                                            commanded open at t_k + release_delay

An FMU with the input ``theta2_l`` (a link-side encoder on link 2) gets the plant's true link-2
angle there (an ideal encoder); one without ``release_delay`` releases at the sample.

So the torque over [t_k, t_k+1) comes from the measurements at t_k (Gauss-Seidel, no extra delay).
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE, calloc, free
from fmpy.fmi3 import FMU3Slave

INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
LINK_INPUT = "theta2_l"          # optional input: link-side encoder angle of link 2


class Sample(NamedTuple):
    """What the master reads after one doStep."""
    tau1: float                  # N m, held over [t_k, t_k+1)
    tau2: float
    release: bool                # the release command (a level: true from the release sample on)
    release_delay: float         # s in [0, Ts): the hand opens this long after the sample
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
# variable types of the model description, FMI 2 and FMI 3 spellings
REAL_TYPES, INT_TYPES, BOOL_TYPES = ("Real", "Float64"), ("Integer", "Int32"), ("Boolean",)


def _checked(method):
    """fmpy's wrapped call as a raw-style function returning the status (fallback)."""
    def call(component, *args):
        try:
            method(component, *args)
            return 0
        except FMICallException:
            return 3
    return call


class ControllerError(RuntimeError):
    """An FMI call of the controller failed; the message carries the FMU's own log lines."""


class ThrowRefused(ControllerError):
    """The controller refused to start the throw (exitInitializationMode: e.g. the plan with the
    carried estimates exceeds the torque limit). A legitimate outcome of a throw, not a fault."""


class ControllerFMU:
    """One instance of the controller FMU (FMI 2.0 or 3.0 co-simulation) in fmpy, with its log captured.

    The FMI version is read from the FMU's model description: fmus/ThrowController.fmu (2.0,
    FMU2Slave) and fmus/ThrowController3.fmu (3.0, FMU3Slave) behave the same. The FMU is unpacked
    once; `start_throw` resets the instance, sets parameters and initialises it, so many throws
    reuse one instance (estimates are carried by the caller as parameters).
    """

    def __init__(self, fmu_path: str | Path, instance_name: str = "controller", tmp_dir: str | Path | None = None):
        fmu_path = Path(fmu_path)
        if not fmu_path.is_file():
            raise FileNotFoundError(f"controller FMU not found: {fmu_path} (build it with `cosim build`)")
        self.path = fmu_path
        self.model_description = read_model_description(str(fmu_path))
        self.fmi_version = int(str(self.model_description.fmiVersion).split(".")[0])
        if self.fmi_version not in (2, 3):
            raise ValueError(f"{fmu_path}: FMI {self.model_description.fmiVersion} is not supported (2.0 or 3.0)")
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self._unzipdir = extract(str(fmu_path), unzipdir=tempfile.mkdtemp(prefix="throwctl_", dir=tmp_dir))
        self.messages: list[str] = []
        args = dict(guid=self.model_description.guid, unzipDirectory=self._unzipdir,
                    modelIdentifier=self.model_description.coSimulation.modelIdentifier, instanceName=instance_name)
        if self.fmi_version == 3:
            self.slave = FMU3Slave(**args)
            self.slave.instantiate(loggingOn=False, logMessage=self._log3)
            names = {"set_real": "fmi3SetFloat64", "do_step": "fmi3DoStep", "get_real": "fmi3GetFloat64",
                     "get_int": "fmi3GetInt32", "get_bool": "fmi3GetBoolean"}
            c_int, c_bool = ctypes.c_int32, ctypes.c_bool
            # doStep's four output arguments, allocated once
            self._step_out = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
            self._step_ref = [ctypes.byref(x) for x in self._step_out]
        else:
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.slave = FMU2Slave(**args)
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=False)
            names = {"set_real": "fmi2SetReal", "do_step": "fmi2DoStep", "get_real": "fmi2GetReal",
                     "get_int": "fmi2GetInteger", "get_bool": "fmi2GetBoolean"}
            c_int, c_bool = ctypes.c_int, ctypes.c_int
        self._v3 = self.fmi_version == 3
        self._fresh = True
        self.Ts = float(self.variables["Ts"].start)
        # the raw ctypes functions for the hot loop (fmpy's wrappers cost a few us per call)
        raw = getattr(self.slave, "_functions", {})
        self._raw = {key: raw.get(name) or _checked(getattr(self.slave, name)) for key, name in names.items()}
        # prebuilt ctypes buffers for the per-sample exchange (the hot loop)
        self.has_link_input = LINK_INPUT in self.variables
        self.has_release_delay = "release_delay" in self.variables
        self._n_in = 5 if self.has_link_input else 4
        self._vr_in = self._vr_array(INPUTS + ((LINK_INPUT,) if self.has_link_input else ()))
        self._u = (ctypes.c_double * self._n_in)()
        self._n_tau = 3 if self.has_release_delay else 2
        self._vr_tau = self._vr_array(("tau1", "tau2") + (("release_delay",) if self.has_release_delay else ()))
        self._tau = (ctypes.c_double * self._n_tau)()
        self._vr_rel = self._vr_array(("release",))
        self._rel = (c_bool * 1)()
        outs = [v for v in self.model_description.modelVariables if v.causality == "output"]
        self.output_real = [v.name for v in outs if v.type in REAL_TYPES]
        self.output_int = [v.name for v in outs if v.type in INT_TYPES + BOOL_TYPES]
        names_i = [n for n in self.output_int if self.variables[n].type in INT_TYPES]
        names_b = [n for n in self.output_int if self.variables[n].type in BOOL_TYPES]
        self._vr_out_r = self._vr_array(self.output_real)
        self._out_r = (ctypes.c_double * len(self.output_real))()
        self._vr_out_i = self._vr_array(names_i)
        self._out_i = (c_int * len(self._vr_out_i))()
        self._vr_out_b = self._vr_array(names_b)
        self._out_b = (c_bool * len(self._vr_out_b))()
        self._view_r = np.frombuffer(self._out_r, dtype=np.float64)
        self._view_i = np.frombuffer(self._out_i, dtype=np.int32 if self._v3 else np.intc)
        self._view_b = np.frombuffer(self._out_b, dtype=np.bool_ if self._v3 else np.intc)
        self.output_names = self.output_real + names_i + names_b

    # --- helpers ---------------------------------------------------------------------------
    def _log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
        self.messages.append(f"[{name}] {category.decode() if category else ''}: {text}")

    def _log3(self, env, status, category, message):  # FMI 3 logMessage: no instance name
        self._log(env, None, status, category, message)

    def _vr_array(self, names):
        vrs = [self.variables[n].valueReference for n in names]
        return (ctypes.c_uint * len(vrs))(*vrs)

    def _call(self, what, fn, *args):
        n0 = len(self.messages)
        try:
            return fn(*args)
        except FMICallException as exc:
            log = "\n  ".join(self.messages[n0:]) or "(the FMU logged nothing)"
            raise ControllerError(f"controller FMU: {what} failed: {exc}\n  {log}") from None

    def parameter_names(self) -> list[str]:
        return [v.name for v in self.model_description.modelVariables if v.causality == "parameter"]

    def set_values(self, values: dict):
        for name, value in values.items():
            v = self.variables.get(name)
            if v is None or v.causality not in ("parameter", "input"):
                raise ValueError(f"unknown controller parameter '{name}'; allowed: {', '.join(self.parameter_names())}")
            vr = [v.valueReference]
            s = self.slave
            if v.type in REAL_TYPES:
                self._call(f"setting {name} = {value}", s.setFloat64 if self._v3 else s.setReal, vr, [float(value)])
            elif v.type in INT_TYPES:
                self._call(f"setting {name} = {value}", s.setInt32 if self._v3 else s.setInteger, vr, [int(value)])
            elif v.type in BOOL_TYPES:
                self._call(f"setting {name} = {value}", s.setBoolean, vr, [bool(value)])
            else:
                raise ValueError(f"controller parameter '{name}' has unsupported type {v.type}")

    def get(self, names):
        """Values of any variables by name (Real, Integer, Boolean), in the given order."""
        out = []
        for name in names:
            v = self.variables[name]
            s = self.slave
            getter = {"Real": getattr(s, "getReal", None), "Integer": getattr(s, "getInteger", None),
                      "Float64": getattr(s, "getFloat64", None), "Int32": getattr(s, "getInt32", None),
                      "Boolean": s.getBoolean}[v.type]
            out.append(getter([v.valueReference])[0])
        return out

    # --- a throw ---------------------------------------------------------------------------
    def start_throw(self, parameters: dict, inputs, start_time: float = 0.0):
        """Reset, set the parameters and the initial inputs, initialise (the FMU plans here)."""
        if not self._fresh:
            self._call("reset", self.slave.reset)
        self._fresh = False
        self.messages.clear()
        if self._v3:
            self._call("enterInitializationMode", self.slave.enterInitializationMode, None, start_time)
        else:
            self._call("setupExperiment", self.slave.setupExperiment, None, start_time)
            self._call("enterInitializationMode", self.slave.enterInitializationMode)
        self.set_values(parameters)
        self.set_values(dict(zip(INPUTS, inputs)))
        self._call("exitInitializationMode (the FMU plans the throw here)", self.slave.exitInitializationMode)
        self.Ts = self.get(["Ts"])[0]

    def sample(self, t: float, inputs, link_angle: float = 0.0) -> Sample:
        """One controller sample at t with the measured inputs (the four motor-encoder values;
        link_angle goes to the input theta2_l if the FMU has it)."""
        c, f = self.slave.component, self._raw
        n_in, n_out = self._n_in, self._n_tau
        self._u[:4] = inputs
        if n_in == 5:
            self._u[4] = link_angle
        if self._v3:
            status = max(f["set_real"](c, self._vr_in, n_in, self._u, n_in),
                         f["do_step"](c, t, self.Ts, True, *self._step_ref),
                         f["get_real"](c, self._vr_tau, n_out, self._tau, n_out),
                         f["get_bool"](c, self._vr_rel, 1, self._rel, 1))
        else:
            status = max(f["set_real"](c, self._vr_in, n_in, self._u),
                         f["do_step"](c, t, self.Ts, 1),
                         f["get_real"](c, self._vr_tau, n_out, self._tau),
                         f["get_bool"](c, self._vr_rel, 1, self._rel))
        if status > 1:
            raise ControllerError(f"controller FMU failed at t = {t:.4f} s with status "
                                  f"{STATUS_NAMES[min(status, 5)]}:\n  " + "\n  ".join(self.messages[-5:]))
        return Sample(self._tau[0], self._tau[1], bool(self._rel[0]), self._tau[2] if n_out == 3 else 0.0)

    def outputs(self, into: np.ndarray | None = None) -> np.ndarray:
        """All outputs (in `output_names` order) as floats, written into `into` if given."""
        c, f = self.slave.component, self._raw
        nr, ni, nb = len(self._vr_out_r), len(self._vr_out_i), len(self._vr_out_b)
        if self._v3:
            status = max(f["get_real"](c, self._vr_out_r, nr, self._out_r, nr),
                         f["get_int"](c, self._vr_out_i, ni, self._out_i, ni),
                         f["get_bool"](c, self._vr_out_b, nb, self._out_b, nb))
        else:
            status = max(f["get_real"](c, self._vr_out_r, nr, self._out_r),
                         f["get_int"](c, self._vr_out_i, ni, self._out_i),
                         f["get_bool"](c, self._vr_out_b, nb, self._out_b))
        if status > 1:
            raise ControllerError("controller FMU: reading the outputs failed:\n  " + "\n  ".join(self.messages[-5:]))
        if into is None:
            into = np.empty(len(self.output_names))
        nr, ni = len(self._out_r), len(self._out_i)
        into[:nr] = self._view_r
        into[nr:nr + ni] = self._view_i
        into[nr + ni:] = self._view_b
        return into

    def close(self):
        if self.slave is None:
            return
        try:
            self.slave.terminate()
        except Exception:  # noqa: BLE001 - terminate may be illegal in the current state
            pass
        try:
            self.slave.freeInstance()
        finally:
            self.slave = None
            shutil.rmtree(self._unzipdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


ESTIMATES = ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
             "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")


@dataclass
class ThrowResult:
    """What one co-simulated throw gives: the trace (columns with units) and the outcome."""
    columns: list[str]
    units: list[str]
    data: np.ndarray                  # one row per sample
    release_time: float               # s, the release command: the sample of the release edge plus the
                                      # FMU's release_delay (nan if never released)
    predicted_error: float            # m, the controller's predicted target error at release
    target_error: float               # m, measured e = y_e - y_hit (nan if the mark plane was not reached)
    flight: dict = field(default_factory=dict)   # the plant's flight result
    final_estimates: dict = field(default_factory=dict)
    planned_release_time: float = math.nan
    log: list[str] = field(default_factory=list)
    saturated_samples: int = 0        # samples whose torque the controller saturated

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def write_csv(self, path: str | Path) -> Path:
        """The trace in fmpy's CSV convention (quoted column names, `time` first, one row per
        sample, readable by fmpy.util.read_csv and plottable with fmpy.util.plot_result) and its
        units beside it in `<name>.units.json`. Written atomically (temporary file, rename)."""
        path = Path(path)
        header = ",".join(f'"{c}"' for c in self.columns)
        atomic_write(path, lambda f: np.savetxt(f, self.data, delimiter=",", header=header, comments="", fmt="%.17g"))
        units = json.dumps(dict(zip(self.columns, self.units)), indent=1)
        atomic_write(units_path(path), lambda f: f.write(units.encode()))
        return path


def read_trace(path: str | Path) -> ThrowResult:
    """A trace written by ThrowResult.write_csv (its columns, units and data; the outcome fields
    are NaN: they live in the run's rows)."""
    path = Path(path)
    with open(path) as f:
        columns = [c.strip().strip('"') for c in f.readline().rstrip("\n").split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    try:
        units_of = json.loads(units_path(path).read_text())
    except (OSError, ValueError):
        units_of = {}
    return ThrowResult(columns, [units_of.get(c, "") for c in columns], data, math.nan, math.nan, math.nan)


def units_path(trace: Path) -> Path:
    """The units sidecar of a trace CSV."""
    return trace.with_name(trace.stem + ".units.json")


def atomic_write(path: Path, write) -> None:
    """Write a file so that it is either complete or absent: `write(f)` fills a temporary file in
    the same folder (binary mode), which is then renamed over `path`; the temporary file is removed
    on every failure."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


# plant trace columns: PlantState fields (true state) with their units
PLANT_COLUMNS = (("theta1", "rad"), ("theta2", "rad"), ("rotor2_angle", "rad"), ("omega1", "rad/s"),
                 ("omega2", "rad/s"), ("rotor2_rate", "rad/s"), ("belt_twist", "rad"), ("hand_x", "m"),
                 ("hand_y", "m"), ("hand_xdot", "m/s"), ("hand_ydot", "m/s"), ("object_x", "m"),
                 ("object_y", "m"), ("object_xdot", "m/s"), ("object_ydot", "m/s"), ("released", "1"),
                 ("release_instant", "s"))
# release_instant: PlantState.release_time, the instant the object left the hand; -1 while it is
# held (the convention of the FMU's t_release, so that traces stay free of NaN and compare bitwise)
NOT_RELEASED = -1.0
_STATE_FIELDS = tuple(name for name, _ in PLANT_COLUMNS[:-1])


def _plant_row(state) -> list[float]:
    row = [float(getattr(state, name)) for name in _STATE_FIELDS]
    row.append(NOT_RELEASED if state.release_time is None else float(state.release_time))
    return row


def run_throw(controller: ControllerFMU, plant, parameters: dict, *, t_max: float = 2.0,
              record: bool = True) -> ThrowResult:
    """Co-simulate one throw from rest until the object's flight has an outcome (it crosses the
    mark plane, lands or flies away) or t_max; then the object is flown out with the arm unpowered
    if it is still in the air. `parameters` are the controller FMU's (by name)."""
    q0 = (float(parameters.get("theta1_0", 0.0)), float(parameters.get("theta2_0", 0.0)))
    plant.reset(q0=q0)
    try:
        controller.start_throw(parameters, plant.sensors())
    except ControllerError as exc:
        raise ThrowRefused(str(exc)) from None
    Ts = controller.Ts
    n_max = int(math.floor(t_max / Ts + 1e-9))
    out_names = controller.output_names
    columns = ["time", "plant_time", *INPUTS, *out_names, *[c for c, _ in PLANT_COLUMNS]]
    units = ["s", "s", "rad", "rad", "rad/s", "rad/s",
             *[controller.variables[n].unit or "" for n in out_names], *[u for _, u in PLANT_COLUMNS]]
    data = np.full((n_max if record else 0, len(columns)), np.nan)
    a, b = 6, 6 + len(out_names)       # the controller outputs' columns
    released_at = math.nan
    link_encoder = controller.has_link_input and int(parameters.get("link_state_source", 0)) == 2
    n = 0
    for k in range(n_max):
        t = k * Ts
        y = plant.sensors()
        tau1, tau2, release, delay = controller.sample(t, y, plant.state().theta2 if link_encoder else 0.0)
        if release and math.isnan(released_at):
            released_at = t + delay
        if record:
            row = data[k]
            row[0], row[1], row[2:6] = t, plant.t, y
            controller.outputs(into=row[a:b])
            row[b:] = _plant_row(plant.state())
        n = k + 1
        plant.step((tau1, tau2), release, Ts, release_delay=delay)
        if plant.flight_result().status not in ("held", "pending"):
            break
    flight = plant.flight_result()
    if flight.status in ("held", "pending"):
        flight = plant.finish_flight()
    est = dict(zip(ESTIMATES, controller.get(ESTIMATES)))
    e_pred, t_plan, n_sat = controller.get(["e_y_pred", "t_r_plan", "sat_count"])
    target = flight.target_error if flight.target_error is not None else math.nan
    return ThrowResult(columns=columns, units=units, data=data[:n] if record else data,
                       release_time=released_at, predicted_error=e_pred, target_error=target,
                       flight=_as_dict(flight), final_estimates=est, planned_release_time=t_plan,
                       log=list(controller.messages), saturated_samples=int(n_sat))


def _as_dict(flight) -> dict:
    import dataclasses
    d = dataclasses.asdict(flight)
    d["status"] = flight.status
    return d
