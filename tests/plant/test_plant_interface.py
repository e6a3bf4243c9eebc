"""Stepping contract: determinism, reset, chunking, the encoders."""

import math

import numpy as np
import pytest

from plant import ArmPlant, PlantConfig
from plant_helpers import pd_throw


def test_same_inputs_give_bit_identical_traces_and_reset_is_a_fresh_start():
    plant = ArmPlant(PlantConfig(encoder_counts_per_rev=2**17, encoder_noise_rad=1e-5,
                                 release_latency_s=0.0023))
    r1, tr1 = pd_throw(plant, record=True)
    s1 = [plant.sensors()]
    r2, tr2 = pd_throw(plant, record=True)  # pd_throw resets the same instance
    s2 = [plant.sensors()]
    r3, tr3 = pd_throw(ArmPlant(plant.config), record=True)  # a new instance
    assert tr1 == tr2 == tr3 and r1 == r2 == r3 and s1 == s2
    assert r1.status == "hit"


def test_configure_reuses_the_system_and_gives_the_throw_of_a_new_plant():
    """configure(config) on a used plant (the campaign's workers reuse one plant per process):
    each of four disturbed configurations, and a belt that needs another internal step (a
    rebuild), throws bit for bit as ArmPlant(config) does."""
    import dataclasses
    from plant import Disturbance
    rng = np.random.default_rng(5)
    configs = [Disturbance().sample(rng).apply(PlantConfig()) for _ in range(4)]
    configs.append(dataclasses.replace(configs[0], belt_stiffness_Nm_per_rad=2500.0))
    reused = ArmPlant(PlantConfig())
    for c in configs:
        reused.configure(c)
        fresh = ArmPlant(c)
        assert reused.numerics == fresh.numerics
        r1, tr1 = pd_throw(reused, record=True)
        r2, tr2 = pd_throw(fresh, record=True)
        assert r1 == r2 and tr1 == tr2


def test_one_chunk_equals_many_small_chunks():
    """Stepping 6 ms at once or as 12 x 0.5 ms (a given internal step) with the same torque is
    the same integration
    (time is n * h_int; only round-off in the step size may differ): 1e-13 rad."""
    a, b = (ArmPlant(PlantConfig(internal_step_s=0.0005)) for _ in range(2))
    for k in range(20):
        tau = (5.0 + 0.1 * k, 2.0)
        a.step(tau)
        for _ in range(12):
            b.step(tau, h=0.0005)
    sa, sb = a.state(), b.state()
    assert sa.t == pytest.approx(sb.t, abs=1e-15)
    assert abs(sa.theta1 - sb.theta1) < 1e-13 and abs(sa.theta2 - sb.theta2) < 1e-13


def test_encoder_quantisation_and_drive_rate():
    """With 4096 counts/rev the angle reads floor(theta / q) q (q = 2 pi / 4096 = 1.53 mrad), so
    0 <= theta - theta_m < q, and the rate is the difference of the last two readings over the
    drive's 0.5 ms window: a multiple of q / w = 3.07 rad/s within q/w of the true rate when
    the rate is smooth."""
    cfg = PlantConfig(encoder_counts_per_rev=4096)
    plant = ArmPlant(cfg)
    q = 2 * math.pi / 4096
    for k in range(40):
        plant.step((6.0, 2.5))
        st, m = plant.state(), plant.sensors()
        assert 0.0 <= st.theta1 - m[0] < q and 0.0 <= st.rotor2_angle - m[1] < q
        assert abs(m[0] / q - round(m[0] / q)) < 1e-6
        w = cfg.encoder_rate_window_s
        assert abs(m[2] * w / q - round(m[2] * w / q)) < 1e-6
        assert abs(m[2] - st.omega1) < q / w + 0.5


def test_encoder_noise_has_the_configured_size_and_is_seeded():
    """At rest (holding torque) the readings scatter with sd = 1e-5 rad about the true angle
    (sample sd within 20 % over 200 readings: the sd of a sample sd of n = 200 is 5 %)."""
    from plant import rigid_parameters
    cfg = PlantConfig(encoder_noise_rad=1e-5, encoder_noise_seed=7)
    p = rigid_parameters(cfg)
    plant = ArmPlant(cfg)
    e = []
    for _ in range(200):
        plant.step((p["Mg1"], p["Mg2"]))
        e.append(plant.sensors()[0] - plant.state().theta1)
    assert np.std(e) == pytest.approx(1e-5, rel=0.2)
    assert abs(np.mean(e)) < 3e-6


def test_drive_rate_is_the_same_for_one_chunk_and_for_internal_steps():
    """The drive differences its last two readings encoder_rate_window_s apart, whatever the
    master's chunk: stepping 6 ms at once or in internal steps gives the same sensor values
    (1e-9 rad/s)."""
    cfg = PlantConfig(encoder_counts_per_rev=2**17)
    a, b = ArmPlant(cfg), ArmPlant(cfg)
    for k in range(10):
        a.step((6.0, 2.5))
        for _ in range(b.numerics.steps_per_sample):
            b.step((6.0, 2.5), h=b.numerics.internal_step_s)
        assert np.allclose(a.sensors(), b.sensors(), atol=1e-9, rtol=0)


def test_previous_drive_reading_from_the_end_state_is_within_a_fiftieth_of_a_count():
    """The drive's reading one window (0.5 ms) before the chunk end comes from the end state by a
    backward Taylor step theta - omega w + alpha w^2 / 2 (alpha from the last RK4 stage), so one
    SolveSteps call per chunk suffices. Its error is the jerk term w^3 |jerk| / 6: the belt mode
    (39 Hz, omega = 247 1/s) with twist oscillations of ~1 mrad gives a rotor jerk of
    ~1.5e4 rad/s^3, i.e. 3e-7 rad. Reference: the same demo throw with a given 0.5 ms step
    stepped as 5.5 ms + 0.5 ms, so the true angles at t - w are on the grid. An encoder of 2^46
    counts (quantum 9e-14 rad) without noise makes the reading recoverable from the sensors:
    theta_m(t - w) = theta_m(t) - w omega_m. Bound: 1e-6 rad, 2 % of the 48 urad count of the
    disturbance model's encoders (measured 7e-8 rad for motor 1, 3.7e-7 rad for motor 2)."""
    from plant import rigid_parameters
    from plant_helpers import DemoThrow, Reference, demo_torque
    cfg = PlantConfig(internal_step_s=0.0005, encoder_counts_per_rev=2**46)
    fine = ArmPlant(cfg)
    grid = ArmPlant(PlantConfig(internal_step_s=0.0005))
    d = DemoThrow()
    ref, p = Reference(cfg, d), rigid_parameters(cfg)
    w = cfg.encoder_rate_window_s
    worst = np.zeros(2)
    for k in range(134):
        tau = demo_torque(p, ref, d, k * cfg.sample_period_s, grid.sensors())
        release = k == round(ref.t_r / cfg.sample_period_s)
        fine.step(tau, release=release)
        grid.step(tau, release=release, h=cfg.sample_period_s - w)
        st = grid.state()
        grid.step(tau, h=w)
        ms = fine.sensors()
        est = (ms[0] - w * ms[2], ms[1] - w * ms[3])
        worst = np.maximum(worst, np.abs(np.subtract(est, (st.theta1, st.rotor2_angle))))
    a, b = grid.state(), fine.state()
    assert abs(a.theta1 - b.theta1) < 1e-12 and abs(a.rotor2_angle - b.rotor2_angle) < 1e-12
    assert np.all(worst < 1e-6)


def test_reset_restarts_the_solver_to_a_fresh_start_after_any_use():
    """reset() no longer rebuilds the Exudyn system; it restores the held-object link data,
    torque, load and initial state and initialises the solver again. After a throw with drag
    and latency, a reset to another pose, a runaway (PlantError) and the diagnostic
    accelerations_at, the next throw is bit-identical to a new plant's."""
    from plant import PlantError
    cfg = PlantConfig(air_drag=True, release_latency_s=0.0023, encoder_counts_per_rev=2**17,
                      encoder_noise_rad=1e-5)
    fresh = pd_throw(ArmPlant(cfg), record=True)
    plant = ArmPlant(cfg)
    pd_throw(plant)
    plant.reset(q0=(0.3, -0.2), preload_belt=False)
    plant.step((1.0, 1.0))
    with pytest.raises(PlantError):
        plant.step((1e6, 0.0))
    plant.accelerations_at((0.1, 0.2, 0.3), (1.0, 2.0, 3.0), (4.0, 5.0))
    again = pd_throw(plant, record=True)
    assert again == fresh and again[0].status == "hit"


def test_fast_exudyn_module_is_selected_per_process_and_agrees_to_rounding():
    """PLANT_EXUDYN_FAST=1 in the environment makes plant load exudynCPPfast (if the CPU has
    AVX2); the demo throw's hit height then agrees with the checked module's to 1e-12 m (both
    integrate the same equations; the fast build only skips range checks and vectorises,
    measured differences 1e-16 .. 1e-13 m). Without it the checked module is loaded."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    code = ("import json, plant, plant_helpers; "
            "r = plant_helpers.pd_throw(plant.ArmPlant())[0]; "
            "print(json.dumps([plant.EXUDYN_MODULE, r.y_hit]))")
    here = Path(__file__).resolve().parent
    out = {}
    for fast in ("0", "1"):
        env = dict(os.environ, PLANT_EXUDYN_FAST=fast,
                   PYTHONPATH=os.pathsep.join([str(here.parents[1]), str(here.parent / "helpers")]))
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True, cwd=here.parent)
        out[fast] = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["0"][0] == "exudynCPP"
    has_avx2 = "avx2" in Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() \
        else False
    assert out["1"][0] == ("exudynCPPfast" if has_avx2 else "exudynCPP")
    assert abs(out["1"][1] - out["0"][1]) < 1e-12
