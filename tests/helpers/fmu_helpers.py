"""Helpers for the FMU's tests: a raw fmpy harness around the controller FMU (Controller), the
FMU's own files (fmu_xml, fmu_source), a rigid arm simulated here for closed loops (closed_loop,
TRUE_PHI), the t_c that puts the plan on the sample grid, and a numpy re-implementation of the
release predictor (predict, target_error, rises_once); carried co-simulated throws with the FMU's
log on (logged_throws). Imported by the test files; not a test file itself."""
from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
from scipy.linalg import expm
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)

INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
ESTIMATES = ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
             "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")


SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"


def fmu_xml(fmu_file) -> ET.Element:
    """The root of the model description inside a built FMU (generated, not in the source tree)."""
    with zipfile.ZipFile(fmu_file) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def fmu_source(fmu_file, name: str) -> str:
    """A file of the FMU's sources/ folder (e.g. the generated variables.h)."""
    with zipfile.ZipFile(fmu_file) as z:
        return z.read(f"sources/{name}").decode()


def needed_libraries(library) -> list[str]:
    """The NEEDED entries of an ELF shared library's dynamic section (readelf -d): the libraries
    the dynamic loader brings in with it. None where readelf is not installed."""
    import re
    import subprocess
    if shutil.which("readelf") is None:
        return None
    out = subprocess.run(["readelf", "-d", str(library)], capture_output=True, text=True, check=True).stdout
    return re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", out)


def fmu_binary(fmu_file, out_dir) -> Path:
    """The FMU's binary for this platform (FMI 2 or FMI 3 folder), extracted into out_dir."""
    with zipfile.ZipFile(fmu_file) as z:
        name = next(n for n in z.namelist() if n.startswith("binaries/") and n.endswith(
            "/ThrowController.so") and ("linux64" in n or "x86_64-linux" in n or "aarch64-linux" in n))
        z.extract(name, out_dir)
    return Path(out_dir) / name


def hand_written_c() -> str:
    """All C files of controller_fmu_src, concatenated (for checks on what the code uses)."""
    return "".join(p.read_text() for p in sorted(SRC.rglob("*.c")))


# The harness plans with t_t and t_c as given unless a test says otherwise, so that the tests of
# the planner and the controller see the plan of their own parameters (the FMU's default,
# release_on_grid = 2, moves t_t to put the release on a sample).
HARNESS_DEFAULTS = {"release_on_grid": 0}


class Controller:
    """The controller FMU stepped sample by sample at t_k = startTime + k Ts."""

    def __init__(self, fmu_file, params: dict | None = None, *, start_time: float = 0.0,
                 initialize: bool = True, logging_on: bool = True, inputs=(0.0, 0.0, 0.0, 0.0),
                 plan_as_given: bool = True):
        self.md = read_model_description(str(fmu_file))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self._dir = extract(str(fmu_file), unzipdir=tempfile.mkdtemp(prefix="ctltest_"))
        self.messages: list[tuple[int, str, str]] = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        cb.componentEnvironment = None
        self._cb = cb
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="ctl")
        self.slave.instantiate(callbacks=cb, loggingOn=logging_on)
        self.start_time = start_time
        self.k = 0
        self.Ts = float(self.vars["Ts"].start)
        self.defaults = HARNESS_DEFAULTS if plan_as_given else {}
        if initialize:
            self.initialize(params or {}, inputs=inputs)

    def _log(self, env, instance, status, category, message):
        self.messages.append((status, (category or b"").decode(), (message or b"").decode("utf-8", "replace")))

    def log_text(self, min_status: int = 0) -> str:
        return "\n".join(m for s, _, m in self.messages if s >= min_status)

    def initialize(self, params: dict, inputs=(0.0, 0.0, 0.0, 0.0)):
        self.slave.setupExperiment(startTime=self.start_time)
        self.slave.enterInitializationMode()
        self.set({**self.defaults, **params})
        self.set(dict(zip(INPUTS, inputs)))
        self.slave.exitInitializationMode()
        self.Ts = self.get("Ts")
        self.k = 0

    def set(self, values: dict):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.slave.setInteger([v.valueReference], [int(value)])
            else:
                self.slave.setBoolean([v.valueReference], [bool(value)])

    def get(self, *names):
        out = []
        for name in names:
            v = self.vars[name]
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean}[v.type]
            out.append(getter([v.valueReference])[0])
        return out[0] if len(out) == 1 else out

    @property
    def t(self) -> float:
        return self.start_time + self.k * self.Ts

    def step(self, inputs=None, samples: int = 1):
        """setReal(inputs) + doStep(t_k, samples * Ts); the outputs then belong to the last sample."""
        if inputs is not None:
            self.set(dict(zip(INPUTS, inputs)))
        self.slave.doStep(self.t, samples * self.Ts)
        self.k += samples

    def status(self, fn, *args) -> int:
        """The FMI status of a call (fmpy raises on Error and above)."""
        try:
            fn(*args)
        except FMICallException as exc:
            return exc.status
        return 0

    def close(self):
        try:
            self.slave.freeInstance()
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def init_error(fmu_file, params: dict) -> str:
    """The error exitInitializationMode logs for these parameters ('' if it accepts them)."""
    from fmpy.fmi1 import FMICallException
    with Controller(fmu_file, initialize=False, plan_as_given=False) as c:
        try:
            c.initialize(params)
        except FMICallException:
            return c.log_text(min_status=3)
    return ""


def scenario_on_grid(fmu_file, k: int = 51, lo: float = 0.002, hi: float = 0.05) -> float:
    """t_c for which the FMU plans t_r = k Ts (bisection on the FMU's own t_r_plan, monotone here)."""
    def t_r(t_c):
        with Controller(fmu_file, {"t_c": t_c}, logging_on=False) as c:
            return c.get("t_r_plan")
    target = k * 0.006
    f_lo, f_hi = t_r(lo) - target, t_r(hi) - target
    assert f_lo * f_hi < 0, (f_lo, f_hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f = t_r(mid) - target
        if f == 0 or hi - lo < 1e-16:
            break
        if (f < 0) == (f_lo < 0):
            lo, f_lo = mid, f
        else:
            hi = mid
    return mid


# --- a rigid arm (Eq. 1) for closed-loop tests ---------------------------------------------------

# true parameters of the rigid model, docs/paper.md section 2 order per joint: [M12, Mjj, Mgj, Dj, Fj]
TRUE_PHI = np.array([[0.0462, 0.1332, 4.47, 0.05, 0.1], [0.0462, 0.0408, 1.49, 0.05, 0.1]])


def rigid_arm_rhs(x, tau, a=TRUE_PHI):
    """Eq. 1: M(q) q'' + C(q, q') q' + d(q') + g(q) = tau, x = [th1, th2, th1', th2']."""
    th1, th2, w1, w2 = x
    M12, M11, Mg1, D1, F1 = a[0]
    _, M22, Mg2, D2, F2 = a[1]
    s, c = np.sin(th2 - th1), np.cos(th2 - th1)
    M = np.array([[M11, M12 * c], [M12 * c, M22]])
    rhs = np.array([tau[0] + M12 * s * w2 ** 2 - D1 * w1 - F1 * np.sign(w1) - Mg1 * np.cos(th1),
                    tau[1] - M12 * s * w1 ** 2 - D2 * (w2 - w1) - F2 * np.sign(w2 - w1) - Mg2 * np.cos(th2)])
    return np.array([w1, w2, *np.linalg.solve(M, rhs)])


def rigid_arm_rk4(x, tau, h, a=TRUE_PHI):
    """One RK4 step of h of the rigid arm (rigid_arm_rhs) with the torque tau held."""
    k1 = rigid_arm_rhs(x, tau, a)
    k2 = rigid_arm_rhs(x + h / 2 * k1, tau, a)
    k3 = rigid_arm_rhs(x + h / 2 * k2, tau, a)
    k4 = rigid_arm_rhs(x + h * k3, tau, a)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


OUT_NAMES = ("tau1", "tau2", "qd1", "qd2", "qd1_dot", "qd2_dot", "e_y_pred", "t_R", "t_release") + ESTIMATES


def closed_loop(fmu_file, params: dict, *, n_samples: int, a=TRUE_PHI, substeps: int = 24):
    """Co-simulate the FMU with the rigid arm: measurements at t_k, torque held over [t_k, t_k+1)
    (6 ms ZOH), RK4 with `substeps` steps per sample. Returns arrays per sample k."""
    with Controller(fmu_file, params, logging_on=True) as c:
        x = np.array([c.get("theta1_0"), c.get("theta2_0"), 0.0, 0.0])
        Ts = c.Ts
        h = Ts / substeps
        rec = {n: [] for n in ("x", "release", "estimating", "saturated") + OUT_NAMES}
        for k in range(n_samples):
            c.step(list(x))
            vals = c.get(*OUT_NAMES)
            for n, v in zip(OUT_NAMES, vals):
                rec[n].append(v)
            rec["release"].append(c.get("release"))
            rec["estimating"].append(c.get("estimating"))
            rec["saturated"].append(c.get("saturated"))
            rec["x"].append(x.copy())
            tau = np.array(vals[:2])
            for _ in range(substeps):
                x = rigid_arm_rk4(x, tau, h, a)
        out = {n: np.array(v) for n, v in rec.items()}
        out["k_r"] = c.get("k_r_plan")
        out["Ts"] = Ts
        out["log"] = list(c.messages)
        out["phi"] = np.stack([out[n] for n in ESTIMATES], axis=-1).reshape(-1, 2, 5)
    return out


# --- the release predictor in numpy (Eq. 20-21, docs/design.md section 4) --------------------------

L1 = L2 = 0.304         # the paper scenario the predictor tests use
G, XE, YE = 9.81, -2.0, 0.5
LAM = np.array([20.0, 20.0])
KD = np.array([2.0, 1.0])


def target_error(q, qdot):
    """Eq. 15 hand state, t_f = (x_e - x)/x' (Eq. 21 with 1/x' for the typo), e_y; None if t_f <= 0."""
    x = L1 * np.cos(q[0]) + L2 * np.cos(q[1])
    y = L1 * np.sin(q[0]) + L2 * np.sin(q[1])
    xd = -L1 * np.sin(q[0]) * qdot[0] - L2 * np.sin(q[1]) * qdot[1]
    yd = L1 * np.cos(q[0]) * qdot[0] + L2 * np.cos(q[1]) * qdot[1]
    if xd == 0:
        return None
    tf = (XE - x) / xd
    if tf <= 0:
        return None
    return YE - (y + yd * tf - 0.5 * G * tf ** 2)


def predict(r, k, k_last, latency=0.0, plan=None, reference_loop=False):
    """Eq. 20 with M_hat from the estimates at sample k (M12 = mean of the two), constant; exact
    one-sample propagation with expm; candidates n = k .. k_last; smallest |e_y|, first on ties.
    latency > 0 (with the `plan` for the reference between samples): the object leaves `latency`
    after the candidate sample, so the error state is propagated by expm(A latency) beyond t_n and
    the reference is taken at t_n + latency. reference_loop: the error dynamics of a model torque
    on the reference, e'' = -M^-1 KD (e' + Lambda e), instead of Eq. 20 (the FMU's
    release_error_dynamics = 1 with the nominal compensator or the robust law's regressor)."""
    from cosim.trajectory import reference
    q, qdot = r["x"][k, :2], r["x"][k, 2:]
    phi = r["phi"][k]
    m12 = 0.5 * (phi[0, 0] + phi[1, 0]) * np.cos(q[1] - q[0])
    M = np.array([[phi[0, 1], m12], [m12, phi[1, 1]]])
    MK = np.linalg.solve(M, np.diag(KD))
    own = np.zeros((2, 2)) if reference_loop else np.diag(LAM)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-MK @ np.diag(LAM), -own - MK]])
    Phi, PhiL = expm(A * r["Ts"]), expm(A * latency)
    qd = np.stack([r["qd1"], r["qd2"]], axis=1)
    qd_dot = np.stack([r["qd1_dot"], r["qd2_dot"]], axis=1)
    x = np.concatenate([qd[k] - q, qd_dot[k] - qdot])
    best, best_e = None, None
    for n in range(k, k_last + 1):
        if n > k:
            x = Phi @ x
        if latency > 0.0:
            xl = PhiL @ x
            ql, ql_dot, _ = reference(plan, n * r["Ts"] + latency)
            e_y = target_error(ql - xl[:2], ql_dot - xl[2:])
        else:
            e_y = target_error(qd[n] - x[:2], qd_dot[n] - x[2:])
        if e_y is not None and (best is None or abs(e_y) < abs(best_e)):
            best, best_e = n, e_y
    return best, best_e


def rises_once(release):
    edges = np.flatnonzero(np.diff(np.concatenate([[0], release.astype(int)])) == 1)
    assert len(edges) == 1 and np.all(release[edges[0]:])
    return int(edges[0])


def logged_throws(fmu_file, overrides: dict, preset: str = "proposed", n: int = 1, extra: dict | None = None):
    """n carried throws of the scenario with these overrides (cosim.master.run_throw on the
    seeded disturbed plant), the FMU's log on: (result, the messages of that throw) per throw;
    the estimates carried except for the nominal compensator, the landing state always."""
    from cosim import master
    from cosim.controller_fmu import ControllerFMU
    from cosim.presets import PRESETS
    from cosim.scenario import load_scenario
    from cosim.tasks import make_plant
    scenario = load_scenario(overrides=overrides)
    params = scenario.controller_parameters({**PRESETS[preset], **(extra or {})})
    with ControllerFMU(fmu_file) as ctl:
        ctl.slave.setDebugLogging(True, [])
        rows = []
        for t in range(n):
            n0 = len(ctl.messages)
            r = master.run_throw(ctl, make_plant(scenario, scenario.experiment.seed, t), params)
            rows.append((r, ctl.messages[n0:]))
            params = {**params, **master.carried(r, estimates=preset != "nominal")}
    return rows
