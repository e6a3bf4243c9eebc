"""The controller FMU in fmpy: one instance of ThrowController.fmu (FMI 2.0) or
ThrowController3.fmu (FMI 3.0), its log captured, a throw started by `start_throw` and sampled by
`sample` through raw ctypes calls (the master's hot loop), and the check of a scenario's settings
by the FMU itself (`check_settings`)."""
from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE, calloc, free
from fmpy.fmi3 import FMU3Slave

from cosim.presets import PRESETS, SERIES
from cosim.scenario import check_controller_table, load_scenario, parse_seeds, raise_if, Scenario, SettingsError

INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
LINK_INPUT = "theta2_l"          # optional input: link-side encoder angle of link 2
ESTIMATES = ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
             "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")
# landing feedback (docs/design.md section 10): the inputs a camera at the mark feeds (the plant
# FMU's outputs of the same names), the outputs that are the learnt state, carried to the next
# throw's parameters of the same name with "_0" (as the estimates), and what else it reports
LANDING_INPUTS = ("target_error", "hit")
LANDING_CARRIED = ("landing_bias", "landing_bias_sd", "landing_scatter", "landing_contradicted",
                   "landing_last_residual", "landing_count")
LANDING_OUTPUTS = LANDING_CARRIED + ("landing_residual", "landing_updated", "e_y_pred_sd", "trust_flags")
# the sensing check (rate_estimate = 2, docs/design.md section 6.7): its finding, carried to the
# next throw's coarse_sensing_0 like the landing state, and the rates' scatter it is based on
SENSING_CARRIED = ("coarse_sensing",)
SENSING_OUTPUTS = SENSING_CARRIED + ("rate_noise",)
CARRIED = LANDING_CARRIED + SENSING_CARRIED    # every output carried to its "_0" parameter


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


def value_type_error(name: str, value, variable) -> str | None:
    """None if `value` fits the model-description type of `variable`, else the message."""
    import numbers
    kind = variable.type
    is_bool = isinstance(value, (bool, np.bool_))
    if kind in REAL_TYPES:
        ok, want = isinstance(value, numbers.Real) and not is_bool, "a number (Real)"
    elif kind in INT_TYPES:
        ok, want = isinstance(value, numbers.Integral) and not is_bool, "an integer (Integer)"
    elif kind in BOOL_TYPES:
        ok, want = is_bool, "true or false (Boolean)"
    else:
        return None
    if ok:
        return None
    return f"controller parameter {name} = {_short_repr(value)} must be {want}, not {type(value).__name__}"


def _short_repr(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 12] + f"... ({len(text)} characters)"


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
        self._lean = None            # the FMU's functions for sampler(), looked up once
        self._set_plans: dict = {}   # set_values: the checked names and types -> their batches
        self._get_plans: dict = {}   # get: a list of names -> its calls
        self._fresh = True
        self.Ts = float(self.variables["Ts"].start)
        # the raw ctypes functions for the hot loop (fmpy's wrappers cost a few us per call)
        raw = getattr(self.slave, "_functions", {})
        self._raw = {key: raw.get(name) or _checked(getattr(self.slave, name)) for key, name in names.items()}
        # prebuilt ctypes buffers for the per-sample exchange (the hot loop)
        self.has_link_input = LINK_INPUT in self.variables
        self.has_release_delay = "release_delay" in self.variables
        self.has_landing = all(n in self.variables for n in LANDING_INPUTS + LANDING_OUTPUTS)
        self.has_sensing = all(n in self.variables for n in SENSING_OUTPUTS)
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
        """Set parameters (and inputs) by name. Each value must be of the variable's type in the
        model description: a Real a number (not a bool), an Integer an int (not a float, a bool
        or a text), a Boolean a bool; anything else is a ValueError naming the variable, its
        value and its type (never converted: 1.5 is not mode 1). Each type's values go in one
        call (the FMU sets them one by one, in this order); if the FMU refuses one, they go name
        by name, so the error names the first bad one as it would alone."""
        if not isinstance(values, dict):
            raise ValueError(f"controller parameters must be a dict name -> value, not {type(values).__name__}")
        # The checks depend on the names and the values' types only: a throw's parameters
        # (the same names and types every throw, other values) are checked and grouped once
        key = tuple(zip(values, map(type, values.values())))
        plan = self._set_plans.get(key)
        if plan is None:
            for name, value in values.items():
                self._checked(name, value)
            plan = self._set_plan(values)
            if len(self._set_plans) >= 64:
                self._set_plans.clear()
            self._set_plans[key] = plan
        n0 = len(self.messages)
        if plan and self._set_batched(values, plan):
            return
        del self.messages[n0:]
        self._set_one_by_one(values)

    def _checked(self, name, value):
        """The model variable of a parameter or input `name` for `value`, else a ValueError."""
        v = self.variables.get(name) if isinstance(name, str) else None
        if v is None or v.causality not in ("parameter", "input"):
            raise ValueError(f"unknown controller parameter {_short_repr(name)}; "
                             f"allowed: {', '.join(self.parameter_names())}")
        problem = value_type_error(name, value, v)
        if problem:
            raise ValueError(problem)
        return v

    def _set_plan(self, values: dict):
        """For checked `values`: per type ("r", "i", "b"), the value references and the positions
        of its values in `values`, in their order; None if a type cannot be set in one call."""
        groups = {"r": ([], []), "i": ([], []), "b": ([], [])}
        for pos, name in enumerate(values):
            v = self.variables[name]
            kind = "r" if v.type in REAL_TYPES else "i" if v.type in INT_TYPES else "b" if v.type in BOOL_TYPES else None
            if kind is None:
                return None
            groups[kind][0].append(v.valueReference)
            groups[kind][1].append(pos)
        return tuple((kind, vrs, pos) for kind, (vrs, pos) in groups.items() if vrs)

    def _set_batched(self, values: dict, plan) -> bool:
        items = list(values.values())
        convert = {"r": float, "i": int, "b": bool}
        s = self.slave
        setters = {"r": s.setFloat64 if self._v3 else s.setReal, "i": s.setInt32 if self._v3 else s.setInteger,
                   "b": s.setBoolean}
        try:
            batches = [(setters[kind], vrs, [convert[kind](items[i]) for i in pos]) for kind, vrs, pos in plan]
        except (TypeError, ValueError):
            return False
        try:
            for setter, vrs, vals in batches:
                setter(vrs, vals)
        except FMICallException:
            return False
        return True

    def _set_one_by_one(self, values: dict):
        for name, value in values.items():
            v = self._checked(name, value)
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
        """Values of any variables by name (Real, Integer, Boolean), in the given order (one
        call per type)."""
        key = tuple(names)
        plan = self._get_plans.get(key)
        if plan is None:
            plan = self._get_plans[key] = self._get_plan(key)
        c, out = self.slave.component, [None] * len(key)
        for fn, vrs, n, buf, positions, as_bool in plan:
            if (fn(c, vrs, n, buf, n) if self._v3 else fn(c, vrs, n, buf)) > 1:
                return self._get_slow(names)        # the FMU refused: fmpy's call names the error
            for i, value in zip(positions, buf):
                out[i] = bool(value) if as_bool else value
        return out

    def _get_plan(self, names: tuple) -> tuple:
        """get's calls for `names`: per type, the raw getter, the value references, their count,
        a buffer and the names' positions (prebuilt once per list of names)."""
        if len(self._get_plans) >= 64:
            self._get_plans.clear()
        by_type: dict = {}
        for i, name in enumerate(names):
            v = self.variables[name]
            by_type.setdefault(v.type, []).append((i, v.valueReference))
        c_int, c_bool = (ctypes.c_int32, ctypes.c_bool) if self._v3 else (ctypes.c_int, ctypes.c_int)
        plan = []
        for vtype, items in by_type.items():
            if vtype in REAL_TYPES:
                fn, ctype = self._raw["get_real"], ctypes.c_double
            elif vtype in INT_TYPES:
                fn, ctype = self._raw["get_int"], c_int
            elif vtype in BOOL_TYPES:
                fn, ctype = self._raw["get_bool"], c_bool
            else:
                raise ValueError(f"controller variable type {vtype} cannot be read")
            n = len(items)
            plan.append((fn, (ctypes.c_uint * n)(*[vr for _, vr in items]), n, (ctype * n)(),
                         [i for i, _ in items], vtype in BOOL_TYPES))
        return tuple(plan)

    def _get_slow(self, names):
        s = self.slave
        getters = {"Real": getattr(s, "getReal", None), "Integer": getattr(s, "getInteger", None),
                   "Float64": getattr(s, "getFloat64", None), "Int32": getattr(s, "getInt32", None),
                   "Boolean": s.getBoolean}
        by_type: dict = {}
        for i, name in enumerate(names):
            v = self.variables[name]
            by_type.setdefault(v.type, []).append((i, v.valueReference))
        out = [None] * len(names)
        for vtype, items in by_type.items():
            values = getters[vtype]([vr for _, vr in items])
            if vtype in BOOL_TYPES:
                values = [bool(v) for v in values]     # fmpy's FMI 2 gives the fmi2Boolean's int
            for (i, _), value in zip(items, values):
                out[i] = value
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

    def land(self, t: float, inputs, hit: bool, target_error: float, link_angle: float = 0.0) -> dict:
        """The landing of the throw for the FMU (docs/design.md section 1): set its inputs hit and
        target_error (the measured y_e - y_hit, 0 when not hit), do one more sample at t (the next
        sample time) so that the FMU learns from it, and return the landing outputs by name."""
        self.set_values({"target_error": float(target_error) if hit else 0.0, "hit": bool(hit)})
        self.sample(t, inputs, link_angle)
        names = LANDING_OUTPUTS + (SENSING_OUTPUTS if self.has_sensing else ())
        return dict(zip(names, self.get(names)))

    def sampler(self, exchange: bool = True):
        """`sample` as a function f(t, inputs, link_angle) -> (tau1, tau2, release,
        release_delay) for a master's hot loop (cosim.master.run_throw's in-solver path), the same
        values: the FMU's four functions called without releasing the GIL (ctypes.PyDLL on the
        loaded library), with arguments prebuilt in the C types of the FMI headers, and with
        `exchange` (the default) all four from one C call (cosim/exchange.c, compiled on first
        use; without a C compiler they are four ctypes calls, as with exchange=False): about a
        fifth of the cost of `sample`. Valid until the next start_throw (it takes the current Ts)
        or close."""
        fns = self._lean
        if fns is None:
            lib = ctypes.PyDLL(self.slave.dll._name, handle=self.slave.dll._handle)
            p = "fmi3" if self._v3 else "fmi2"
            fns = self._lean = tuple(getattr(lib, p + n) for n in (
                ("SetFloat64", "DoStep", "GetFloat64", "GetBoolean") if self._v3 else
                ("SetReal", "DoStep", "GetReal", "GetBoolean")))
        from cosim import exchange as exchange_c
        lib = exchange_c.library() if exchange else None
        if lib is not None:
            return self._exchange_sampler(lib, fns)
        set_real, do_step, get_real, get_bool = fns
        c = ctypes.c_void_p(self.slave.component)
        u, vr_in, tau, vr_tau, rel, vr_rel = self._u, self._vr_in, self._tau, self._vr_tau, self._rel, self._vr_rel
        n_in, n_tau = ctypes.c_size_t(self._n_in), ctypes.c_size_t(self._n_tau)
        one = ctypes.c_size_t(1)
        tc, hc = ctypes.c_double(), ctypes.c_double(self.Ts)
        link, delay3 = self._n_in == 5, self._n_tau == 3
        messages = self.messages
        v3 = self._v3
        if v3:
            true, out0, out1, out2, out3 = ctypes.c_bool(True), *self._step_ref
        else:
            true = ctypes.c_int(1)

        def sample(t, inputs, link_angle=0.0):
            if self.slave is None:
                raise ControllerError("controller FMU: sampled after close()")
            u[0:4] = inputs
            if link:
                u[4] = link_angle
            tc.value = t
            if v3:
                status = max(set_real(c, vr_in, n_in, u, n_in), do_step(c, tc, hc, true, out0, out1, out2, out3),
                             get_real(c, vr_tau, n_tau, tau, n_tau), get_bool(c, vr_rel, one, rel, one))
            else:
                status = max(set_real(c, vr_in, n_in, u), do_step(c, tc, hc, true),
                             get_real(c, vr_tau, n_tau, tau), get_bool(c, vr_rel, one, rel))
            if status > 1:
                raise ControllerError(f"controller FMU failed at t = {t:.4f} s with status "
                                      f"{STATUS_NAMES[min(status, 5)]}:\n  " + "\n  ".join(messages[-5:]))
            return tau[0], tau[1], bool(rel[0]), tau[2] if delay3 else 0.0
        return sample

    def _exchange_sampler(self, lib, fns):
        """sampler() with cosim/exchange.c: one C call makes the four FMI calls."""
        from cosim.exchange import Exchange
        addr = ctypes.cast
        x = Exchange(component=self.slave.component,
                     set_real=addr(fns[0], ctypes.c_void_p).value, do_step=addr(fns[1], ctypes.c_void_p).value,
                     get_real=addr(fns[2], ctypes.c_void_p).value, get_bool=addr(fns[3], ctypes.c_void_p).value,
                     vr_in=ctypes.addressof(self._vr_in), n_in=self._n_in, u=ctypes.addressof(self._u),
                     h=self.Ts, vr_tau=ctypes.addressof(self._vr_tau), n_tau=self._n_tau,
                     tau=ctypes.addressof(self._tau), vr_rel=ctypes.addressof(self._vr_rel),
                     rel=ctypes.addressof(self._rel))
        if self._v3:       # doStep's three output flags (consecutive) and its lastSuccessfulTime
            self._step_flags = (ctypes.c_bool * 3)()
            x.step_out = ctypes.addressof(self._step_flags)
            x.step_time = ctypes.addressof(self._step_out[3])
        self._exchange = x              # kept alive with the instance (the pointers are its own)
        call, xp = (lib.exchange_fmi3 if self._v3 else lib.exchange_fmi2), ctypes.addressof(x)
        tau, rel, delay3, messages = self._tau, self._rel, self._n_tau == 3, self.messages

        def sample(t, inputs, link_angle=0.0):
            if self.slave is None:
                raise ControllerError("controller FMU: sampled after close()")
            y0, y1, y2, y3 = inputs
            status = call(xp, t, y0, y1, y2, y3, link_angle)
            if status > 1:
                raise ControllerError(f"controller FMU failed at t = {t:.4f} s with status "
                                      f"{STATUS_NAMES[min(status, 5)]}:\n  " + "\n  ".join(messages[-5:]))
            return tau[0], tau[1], bool(rel[0]), tau[2] if delay3 else 0.0
        return sample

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


def check_settings(scenario: Scenario, fmu_path, presets=None) -> None:
    """Initialise the controller FMU once per controller preset with the scenario's parameters, so
    that whatever the FMU refuses (non-positive gains, an infeasible plan, a torque limit the plan
    exceeds) is reported at configuration with the FMU's own message."""
    from fmpy import read_model_description
    raise_if(check_controller_table(scenario.controller, read_model_description(str(fmu_path))), scenario.source)
    presets = presets or {"nominal": {"mode": 0}, "proposed": {"mode": 2}}
    t_max = scenario.experiment.t_max
    latest = (0.0, "", 0)
    with ControllerFMU(fmu_path, instance_name="settings-check") as c:
        for name, preset in presets.items():
            params = scenario.controller_parameters(preset)
            try:
                c.start_throw(params, (*scenario.start_pose, 0.0, 0.0))
            except (ControllerError, ValueError) as exc:
                raise ValueError(f"{scenario.source}: the controller refuses these settings ({name}): {exc}") from None
            # the last sample the controller may release at: the planned one, or the end of the
            # release-time modification window (mode 2)
            k_r, n_after, mode = c.get(["k_r_plan", "n_mod_after", "mode"])
            latest = max(latest, ((int(k_r) + (int(n_after) if int(mode) == 2 else 0) + 1) * c.Ts, name, int(k_r)))
    if t_max < latest[0] - 1e-9:
        end, name, k_r = latest
        raise SettingsError(scenario.source, [
            f"experiment.t_max = {t_max!r} s ends a throw before the controller's release ({name}: planned at "
            f"sample {k_r}, at the latest by {end:.4g} s); allowed: [{end:.4g}, 60] s"])


def checked_scenario(config, fmu_path: Path, *, seed: int | None = None, throws: int | None = None,
                     out: str | Path | None = None, seeds=None, check: bool = True) -> Scenario:
    """The validated scenario of `config`, with the experiment overrides applied (`seeds`: a list or
    a text as "1-8", cosim.scenario.parse_seeds; `seed` alone sets one seed); every setting the FMU
    refuses is reported here, before any throw (ValueError / SettingsError)."""
    if seed is not None and seeds is not None:
        raise ValueError("seed and seeds exclude each other: give one seed, or several")
    seed_list = None if seeds is None else parse_seeds(seeds, "seeds")
    experiment_overrides = {k: v for k, v in (("seed", seed if seed_list is None else seed_list[0]),
                                              ("seeds", None if seed is None else []), ("seeds", seed_list),
                                              ("n_throws", throws), ("out", None if out is None else str(out)))
                            if v is not None}
    overrides = {"experiment": experiment_overrides} if experiment_overrides else None
    md = read_model_description(str(fmu_path))
    if isinstance(config, Scenario):
        scenario = load_scenario(overrides=_merge_tables(config.tables(), overrides), model_description=md)
        scenario.source = config.source
    elif isinstance(config, dict):
        try:
            scenario = load_scenario(overrides=_merge_tables(config, overrides), model_description=md)
        except SettingsError as exc:
            raise SettingsError("the settings given as a dict", exc.errors) from None
        scenario.source = "settings given as a dict"
    else:
        scenario = load_scenario(config, model_description=md, overrides=overrides)
    if check:
        check_settings(scenario, fmu_path, {name: PRESETS[name] for name in SERIES})
    return scenario


def _merge_tables(base: dict, extra: dict | None) -> dict:
    bad = [k for k, v in base.items() if not isinstance(v, dict)]
    if bad:
        raise SettingsError("the settings given as a dict", [f"'{bad[0]}' must be a table (a dict), not "
                                                             f"{type(base[bad[0]]).__name__}"])
    out = {k: dict(v) for k, v in base.items()}
    for table, values in (extra or {}).items():
        out.setdefault(table, {}).update(values)
    return out
