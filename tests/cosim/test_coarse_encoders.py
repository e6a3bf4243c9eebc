"""The rates from coarse encoders (docs/design.md section 6.7): with a 2^12-count encoder the
drive's differenced rates carry about 3 rad/s of quantisation noise (2 pi / 4096 over the 0.5 ms
window), which the PD law of the measured rates turns into a torque that jumps by about 1.5 N m
from sample to sample; the rate filter (rate_estimate = 1, the default) estimates the rates from
the angles, most of that torque noise is gone, and the throw that
predicts from the motor encoders (link_state_source = 0) lands where the fine encoders' does."""
from __future__ import annotations

import numpy as np
import pytest

from cosim import api

COARSE = {"disturbance": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 0.0}, "experiment": {"seed": 1}}
FINE = {"experiment": {"seed": 1}}
TOLD = {"rate_estimate_angle_sd": 2 * np.pi / 2 ** 12 / np.sqrt(12)}   # a count / sqrt(12): 4.43e-4 rad


def _throw(scenario, **params):
    return api.simulate_throws(scenario, "proposed", throws=1, throw_index=0, parameters=params)[0]


def _torque_jumps(r) -> float:
    """RMS sample-to-sample change of both torques (N m) over the samples before the release."""
    t = np.asarray(r.column("time"))
    held = t < r.release_time
    return float(max(np.sqrt(np.mean(np.diff(np.asarray(r.column(f"tau{j}"))[held]) ** 2)) for j in (1, 2)))


@pytest.fixture(scope="module")
def throws():
    return {"fine": _throw(FINE), "coarse": _throw(COARSE, **TOLD), "coarse_raw": _throw(COARSE, rate_estimate=0),
            "coarse_ls0": _throw(COARSE, link_state_source=0, **TOLD),
            "coarse_ls0_raw": _throw(COARSE, link_state_source=0, rate_estimate=0)}


def test_the_rate_filter_takes_the_quantisation_out_of_the_torque(throws):
    fine, coarse, raw = (_torque_jumps(throws[k]) for k in ("fine", "coarse", "coarse_raw"))
    assert raw > 2.0 * fine                  # the differenced rates' noise in the torque
    # most of it gone (measured: 0.54 N m fine, 0.75 coarse, about 2.8 with the differenced rates)
    assert coarse < 0.5 * raw, (coarse, raw)
    assert coarse < 2.0 * fine, (coarse, fine)


def test_a_throw_on_the_motor_encoders_holds_with_coarse_encoders(throws):
    e, e_raw = abs(throws["coarse_ls0"].target_error), abs(throws["coarse_ls0_raw"].target_error)
    assert e < 0.03, e
    assert e < 0.5 * e_raw, (e, e_raw)
