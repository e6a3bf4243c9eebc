"""The rates from coarse encoders (docs/design.md section 6.7). With a 2^12-count encoder the
drive's differenced rates carry about 3 rad/s of quantisation noise (2 pi / 4096 over the 0.5 ms
window), which the PD law of the measured rates turns into a torque that jumps from sample to
sample. The rate filter (rate_estimate = 1) estimates the rates from the angles; the default
(rate_estimate = 2) runs it beside the measured rates, finds the encoders coarse when the measured
rates scatter about the filter's by more than rate_noise_max, and from then on uses the filter's
rates and predicts from the motor encoders (trust_flags bit 128); the finding is carried to the
next throw (coarse_sensing -> coarse_sensing_0). On the paper robot's fine encoders the default
changes nothing, bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

from cosim import api
from fmu_helpers import logged_throws

COARSE = {"disturbance": {"encoder_counts_per_rev": 2 ** 12, "encoder_noise_rad": 0.0}, "experiment": {"seed": 1}}
FINE = {"experiment": {"seed": 1}}
TOLD = {"rate_estimate_angle_sd": 2 * np.pi / 2 ** 12 / np.sqrt(12)}   # a count / sqrt(12): 4.43e-4 rad
COARSE_BIT = 128
SWITCH = "coarse or noisy encoders"


def _throw(scenario, **params):
    return api.simulate_throws(scenario, "proposed", throws=1, throw_index=0, parameters=params)[0]


def _torque_jumps(r) -> float:
    """RMS sample-to-sample change of both torques (N m) over the samples before the release."""
    t = np.asarray(r.column("time"))
    held = t < r.release_time
    return float(max(np.sqrt(np.mean(np.diff(np.asarray(r.column(f"tau{j}"))[held]) ** 2)) for j in (1, 2)))


def _logged(fmu_file, scenario, preset="proposed", n=1, extra=None):
    """n carried throws with the FMU's log on: (result, messages of that throw) per throw."""
    return logged_throws(fmu_file, {k: v for k, v in scenario.items() if k != "experiment"}, preset, n, extra)


def _switches(log):
    return [m for m in log if SWITCH in m]


@pytest.fixture(scope="module")
def throws():
    return {"fine": _throw(FINE), "fine_raw": _throw(FINE, rate_estimate=0),
            "coarse": _throw(COARSE), "coarse_filter": _throw(COARSE, rate_estimate=1, **TOLD),
            "coarse_raw": _throw(COARSE, rate_estimate=0),
            "coarse_ls0": _throw(COARSE, rate_estimate=1, link_state_source=0, **TOLD),
            "coarse_ls0_raw": _throw(COARSE, link_state_source=0, rate_estimate=0)}


def test_the_rate_filter_takes_the_quantisation_out_of_the_torque(throws):
    fine, filt, raw = (_torque_jumps(throws[k]) for k in ("fine", "coarse_filter", "coarse_raw"))
    assert raw > 2.0 * fine                  # the differenced rates' noise in the torque
    # most of it gone (measured: 0.54 N m fine, 0.75 filtered, about 2.8 with the differenced rates)
    assert filt < 0.5 * raw, (filt, raw)
    assert filt < 2.0 * fine, (filt, fine)


def test_a_throw_on_the_motor_encoders_holds_with_coarse_encoders(throws):
    e, e_raw = abs(throws["coarse_ls0"].target_error), abs(throws["coarse_ls0_raw"].target_error)
    assert e < 0.03, e
    assert e < 0.5 * e_raw, (e, e_raw)


def test_the_default_changes_nothing_on_fine_encoders(throws):
    fine, raw = throws["fine"], throws["fine_raw"]
    assert fine.target_error == raw.target_error and fine.release_time == raw.release_time
    for c in ("tau1", "tau2", "e_y_pred"):
        assert np.array_equal(np.asarray(fine.column(c)), np.asarray(raw.column(c))), c
    assert not fine.landing["trust_flags"] & COARSE_BIT and fine.landing["coarse_sensing"] is False
    assert 0.0 < fine.landing["rate_noise"] < 0.1          # the paper robot: about 0.05 rad/s


def test_the_default_finds_coarse_encoders_says_so_once_and_uses_the_filter(throws):
    c = throws["coarse"]
    assert c.landing["trust_flags"] & COARSE_BIT and c.landing["coarse_sensing"] is True
    assert c.landing["rate_noise"] > 0.2                    # rate_noise_max's default
    # after the switch the torque is as calm as the filter's from the start
    assert _torque_jumps(c) < 0.6 * _torque_jumps(throws["coarse_raw"])


def test_ten_carried_throws_with_coarse_encoders_land_closer_at_the_default():
    """Measured over seeds 1-4 (docs/results.md): mean |e| 19.9 mm at the default, 61.5 mm on
    the measured rates; here seed 1."""
    e = {}
    for name, params in (("default", {}), ("raw", {"rate_estimate": 0})):
        rs = api.simulate_throws(COARSE, "proposed", throws=10, throw_index=0, parameters=params)
        e[name] = float(np.mean([abs(r.target_error) for r in rs]))
    assert e["default"] < 0.04 and e["default"] < 0.5 * e["raw"], e


def test_the_finding_is_said_once_carried_and_withdrawn(fmu_file):
    rows = _logged(fmu_file, COARSE, n=3)
    assert all(r.landing["coarse_sensing"] and r.landing["trust_flags"] & COARSE_BIT for r, _ in rows)
    # one warning in the first throw (naming the scatter and the limit); throws 2 and 3 start
    # coarse (coarse_sensing_0), so they switch nothing and warn nothing
    [(first, log1), (_, log2), (_, log3)] = rows
    assert len(_switches(log1)) == 1 and "rate_noise_max = 0.2 rad/s" in _switches(log1)[0]
    assert "Warning" in _switches(log1)[0]
    assert not _switches(log2) and not _switches(log3)
    # fine encoders: no warning; told coarse by an earlier throw, the throw finds them fine and says so
    [(fine, log)] = _logged(fmu_file, FINE)
    assert not _switches(log) and fine.landing["coarse_sensing"] is False
    [(told, _)] = _logged(fmu_file, FINE, extra={"coarse_sensing_0": True})
    assert told.landing["trust_flags"] & COARSE_BIT and told.landing["coarse_sensing"] is False
    assert told.landing["rate_noise"] < 0.1
    # the paper's presets never switch
    for preset in ("nominal", "paper"):
        [(p, log)] = _logged(fmu_file, COARSE, preset)
        assert not p.landing["trust_flags"] & COARSE_BIT and not _switches(log)
