"""The predictor's 4x4 matrix exponential (predictor.c: scaling and squaring, Taylor degree 19)
against the exact exponential (mpmath, 40 digits) and scipy.linalg.expm, through a tiny C driver
compiled against the model sources.

Tolerance, relative in the max-norm: 1e-14 against the exact value (the C has <= 7 squarings for
these norms, each at most doubling a rounding error of a few ulps; measured worst 8e-15), 5e-14
against scipy (whose own error reaches 3e-14 on the general matrices here). A wrong coefficient or
a missing squaring shows up at >= 1e-6."""
from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src" / "maths"

DRIVER = r"""
#include <stdio.h>
#include "predictor.h"
int main(void) {
    double A[16], E[16];
    for (;;) {
        for (int i = 0; i < 16; i++) if (scanf("%lf", &A[i]) != 1) return 0;
        expm4(A, E);
        for (int i = 0; i < 16; i++) printf("%.17g%c", E[i], i == 15 ? '\n' : ' ');
    }
}
"""


@pytest.fixture(scope="module")
def expm_driver(tmp_path_factory):
    d = tmp_path_factory.mktemp("expm")
    (d / "drv.c").write_text(DRIVER)
    exe = d / "drv"
    cc = shlex.split(os.environ.get("CC", "cc"))
    srcs = [str(SRC / f) for f in ("predictor.c", "planner.c", "control.c", "observer.c", "linalg.c")]
    subprocess.run(cc + ["-std=c99", "-O2", "-DTHROW_LIBM_LINKED", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(SRC),
                         "-o", str(exe), str(d / "drv.c"), *srcs, "-lm"], check=True)

    def run(mats):
        text = "\n".join(" ".join(repr(float(v)) for v in m.ravel()) for m in mats) + "\n"
        out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout
        return [np.array(line.split(), float).reshape(4, 4) for line in out.splitlines()]
    return run


def error_dynamics(M11, M22, M12c, KD, Lam, Ts):
    """A Ts for Eq. 20, x = [e, e']: e'' = -Lambda e' - M^-1 KD (e' + Lambda e)."""
    M = np.array([[M11, M12c], [M12c, M22]])
    MK = np.linalg.solve(M, np.diag(KD))
    return Ts * np.block([[np.zeros((2, 2)), np.eye(2)], [-MK @ np.diag(Lam), -np.diag(Lam) - MK]])


def test_expm4_matches_scipy_to_1e_14(expm_driver):
    rng = np.random.default_rng(7)
    mats = []
    for _ in range(100):  # the predictor's matrices over a wide range of estimates and gains
        M11, M22 = rng.uniform(0.05, 0.4), rng.uniform(0.02, 0.2)
        M12c = rng.uniform(-0.9, 0.9) * np.sqrt(M11 * M22)
        mats.append(error_dynamics(M11, M22, M12c, rng.uniform(0.2, 5, 2), rng.uniform(5, 40, 2), 0.006))
    for scale in (1e-8, 1e-3, 0.1, 0.25, 0.3, 1.0, 3.0, 8.0):  # general matrices, each norm regime
        for _ in range(10):
            a = rng.normal(size=(4, 4))
            mats.append(a / np.abs(a).sum(axis=1).max() * scale)
    mats.append(np.zeros((4, 4)))
    got = expm_driver(mats)
    worst_scipy = max(np.abs(g - expm(m)).max() / np.abs(expm(m)).max() for g, m in zip(got, mats))
    assert worst_scipy < 5e-14, worst_scipy
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 40
    worst = 0.0
    for g, m in zip(got, mats):
        exact = np.array(mpmath.expm(mpmath.matrix(m.tolist())).tolist(), dtype=float)
        worst = max(worst, np.abs(g - exact).max() / np.abs(exact).max())
    assert worst < 1e-14, worst
    assert np.array_equal(got[-1], np.eye(4))
