"""ctypes access to the controller's maths (planner, control, predictor, observer) without the FMU:
the C files are compiled with the FMU's warning flags into a temporary shared library, and the
plain structs of their headers are mirrored here. Imported by the tests/controller/test_release_*.py files."""
from __future__ import annotations

import ctypes
import os
import shlex
import subprocess
import tempfile
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src" / "maths"
MATHS = ("planner.c", "control.c", "predictor.c", "observer.c", "linalg.c", "lookahead.c")
N_PHI = 5
FLEX_NX, OBS_NX, OBS_MAX_MEAS, FLEX_MAX_SUBSTEPS = 6, 8, 3, 32

D = ctypes.c_double
D2, D5 = D * 2, D * 5


class PlanInput(ctypes.Structure):
    _fields_ = [(n, D) for n in ("l1", "l2", "g", "x_e", "y_e", "x_r", "y_r", "t_t", "t_c", "T_dec")] + \
               [("theta0", D2)]


class Plan(ctypes.Structure):
    _fields_ = [("t_r", D), ("t_f", D), ("theta_r", D2), ("w", D2), ("t_S1", D), ("t_S2", D),
                ("t_start", D2), ("Ta", D2), ("Td", D2), ("theta0", D2), ("t_end", D),
                ("n_solutions", ctypes.c_int), ("n_real_roots", ctypes.c_int), ("joint", ctypes.c_int)]


class FlexModel(ctypes.Structure):
    _fields_ = [("phi", D5 * 2), ("k_belt", D), ("d_belt", D), ("J_rotor", D)]


class FlexTrajectory(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("h", D), ("x", (D * FLEX_NX) * (FLEX_MAX_SUBSTEPS + 1)),
                ("xdot", (D * FLEX_NX) * (FLEX_MAX_SUBSTEPS + 1))]


class ObserverGain(ctypes.Structure):
    _fields_ = [("n_meas", ctypes.c_int), ("K", (D * OBS_MAX_MEAS) * OBS_NX), ("iterations", ctypes.c_int),
                ("innov_sd", D * OBS_MAX_MEAS)]


class Lookahead(ctypes.Structure):
    _fields_ = [("x", D * OBS_NX), ("pred", D * OBS_NX), ("tau_flight", D2), ("started", ctypes.c_int),
                ("warned", ctypes.c_int)]


class PredictorInput(ctypes.Structure):
    _fields_ = [(n, D) for n in ("l1", "l2", "g", "x_e", "y_e")] + [("Lambda", D2), ("KD", D2), ("Ts", D),
                                                                   ("latency", D), ("subsample", ctypes.c_int),
                                                                   ("reference_loop", ctypes.c_int)]


class PredictorStart(ctypes.Structure):
    _fields_ = [("q", D2), ("q_dot", D2), ("flex", ctypes.POINTER(FlexTrajectory))]


class PredictorResult(ctypes.Structure):
    _fields_ = [("best", ctypes.c_long), ("delay", D), ("e_y", D), ("e_y_now", D), ("n_valid", ctypes.c_int),
                ("n_eval", ctypes.c_int), ("ok", ctypes.c_int)]


def build(out_dir: str | Path | None = None) -> ctypes.CDLL:
    """Compile the maths files into a shared library (in out_dir or a new temporary folder) and load it."""
    out_dir = Path(out_dir or tempfile.mkdtemp(prefix="cmaths_"))
    lib = out_dir / "libthrowmaths.so"
    cc = shlex.split(os.environ.get("CC", "cc"))
    cmd = cc + ["-std=c99", "-O2", "-DTHROW_LIBM_LINKED", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                "-I", str(SRC), "-o", str(lib), *[str(SRC / f) for f in MATHS], "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    so = ctypes.CDLL(str(lib))
    P = ctypes.POINTER
    sig = {
        "plan_compute": (ctypes.c_int, [P(PlanInput), P(Plan), ctypes.c_char_p, ctypes.c_size_t]),
        "plan_eval": (None, [P(Plan), D, D2, D2, D2]),
        "expm_n": (ctypes.c_int, [ctypes.c_int, P(D), P(D)]),
        "spd_inverse": (ctypes.c_int, [ctypes.c_int, P(D), P(D)]),
        "flex_derivative": (ctypes.c_int, [P(FlexModel), P(D), P(D), P(D)]),
        "flex_substeps": (ctypes.c_int, [P(FlexModel), D]),
        "flex_propagate": (ctypes.c_int, [P(FlexModel), P(D), P(D), D, P(FlexTrajectory)]),
        "flex_trajectory_eval": (None, [P(FlexTrajectory), D, P(D)]),
        "observer_gain": (ctypes.c_int, [P(FlexModel), D, D, ctypes.c_int, P(ObserverGain), ctypes.c_char_p,
                                         ctypes.c_size_t]),
        "observer_start": (None, [P(FlexModel), ctypes.c_int, P(D), P(D), P(D)]),
        "observer_correct": (ctypes.c_double, [P(ObserverGain), P(D), P(D)]),
        "lookahead_start": (None, [P(Lookahead), P(D)]),
        "lookahead_predict": (ctypes.c_int, [P(FlexModel), P(ObserverGain), D, P(Lookahead), P(D), P(D), P(D),
                                             P(D)]),
        "lookahead_commit": (None, [P(Lookahead), P(D)]),
        "predict_release_time": (None, [P(PredictorInput), P(Plan), P(D5 * 2), P(PredictorStart), ctypes.c_long,
                                        ctypes.c_long, P(PredictorResult)]),
        "predict_target_error": (ctypes.c_int, [P(PredictorInput), P(Plan), P(D5 * 2), P(PredictorStart),
                                                ctypes.c_long, D, P(D)]),
    }
    for name, (res, args) in sig.items():
        f = getattr(so, name)
        f.restype, f.argtypes = res, args
    return so


def doubles(values) -> ctypes.Array:
    values = [float(v) for v in values]
    return (D * len(values))(*values)


def phi_array(phi) -> ctypes.Array:
    a = (D5 * 2)()
    for j in range(2):
        for i in range(N_PHI):
            a[j][i] = float(phi[j][i])
    return a


def flex_model(phi, k_belt=400.0, d_belt=0.1, J_rotor=0.01) -> FlexModel:
    return FlexModel(phi=phi_array(phi), k_belt=k_belt, d_belt=d_belt, J_rotor=J_rotor)


def plan(so, x_r=0.265, y_r=0.54, *, t_t=0.8, t_c=0.024684857839036, x_e=-2.0, y_e=0.5, l1=0.304, l2=0.304,
         g=9.81, T_dec=0.0, theta0=(0.0, 0.0)) -> Plan:
    pin = PlanInput(l1=l1, l2=l2, g=g, x_e=x_e, y_e=y_e, x_r=x_r, y_r=y_r, t_t=t_t, t_c=t_c, T_dec=T_dec,
                    theta0=D2(*theta0))
    p, msg = Plan(), ctypes.create_string_buffer(600)
    status = so.plan_compute(ctypes.byref(pin), ctypes.byref(p), msg, 600)
    if status != 0:
        raise ValueError(msg.value.decode())
    return p
