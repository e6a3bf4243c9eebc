"""ArmPlant.run_samples (one solver call for many chunks, the inputs from a callback at each
chunk's start) against the loop of step() it stands for: the same states, sensors and flight,
bit for bit, in every situation the chunked loop handles differently (the release on and between
grid points, a latency beyond the chunk, the single steps near the plane, landed / away / timeout,
drag, encoders with noise, another internal step, a chunk of several samples), and the same
errors at the same chunk."""

import dataclasses
import math

import pytest

from plant import ArmPlant, PlantConfig, PlantError, rigid_parameters
from plant_helpers import DemoThrow, Reference, demo_torque


def demo_inputs(config: PlantConfig, *, delay: float = 0.0, release: bool = True):
    """on_sample(plant, k) of the demo throw (plant_helpers): its torque from the sensors, the
    release commanded at the planned sample with `delay` and held true after it (a level, as the
    controller FMU gives it)."""
    d = DemoThrow()
    ref = Reference(config, d)
    p = rigid_parameters(config)
    Ts = config.sample_period_s
    k_r = round(ref.t_r / Ts)

    def inputs(plant, k):
        tau = demo_torque(p, ref, d, k * Ts, plant.sensors())
        return float(tau[0]), float(tau[1]), release and k >= k_r, delay if k == k_r else 0.0
    return inputs


def stepped(plant, inputs, n, h=None):
    """The loop run_samples stands for; the per-chunk record of (t, sensors, state, flight)."""
    log = []
    for k in range(n):
        log.append((plant.t, plant.sensors(), plant.state(), plant.flight_result()))
        u = inputs(plant, k)
        if u is None:
            break
        plant.step(u[:2], u[2], h, release_delay=u[3])
    return log


def in_solver(plant, inputs, n, h=None):
    log = []

    def on_sample(k):
        log.append((plant.t, plant.sensors(), plant.state(), plant.flight_result()))
        return inputs(plant, k)
    taken = plant.run_samples(n, on_sample, h)
    return log, taken


def end_of(plant):
    return plant.t, plant.sensors(), plant.state(), plant.flight_result()


CASES = {
    "ideal encoders, release at the sample": (PlantConfig(), {}),
    "encoders, noise, latency, release between grid points": (
        PlantConfig(encoder_counts_per_rev=2**17, encoder_noise_rad=1e-5, encoder_noise_seed=3,
                    release_latency_s=0.0023), {"delay": 0.0031}),
    "release on a grid point after the sample": (PlantConfig(), {"delay": 0.0024}),
    "latency beyond the chunk": (PlantConfig(release_latency_s=0.0091), {"delay": 0.0017}),
    "drag and the gripper's kick": (
        PlantConfig(air_drag=True, release_kick_x_m_per_s=-0.2, release_kick_y_m_per_s=0.1), {"delay": 0.001}),
    "landed before the plane": (PlantConfig(target_x_m=-9.0, floor_y_m=0.3), {}),
    "thrown away from the plane": (PlantConfig(target_x_m=3.0, floor_y_m=0.3), {}),
    "timeout": (PlantConfig(flight_time_max_s=0.05), {}),
    "never released": (PlantConfig(), {"release": False}),
    "a given internal step (12 per chunk)": (PlantConfig(internal_step_s=0.0005), {"delay": 0.0013}),
}


@pytest.mark.parametrize("name", list(CASES))
def test_run_samples_is_the_loop_of_step_bit_for_bit(name):
    config, kw = CASES[name]
    inputs = demo_inputs(config, **kw)
    a, b = ArmPlant(config), ArmPlant(config)
    n = 170                                  # past the hit: chunks after the outcome too
    log_a = stepped(a, inputs, n)
    log_b, taken = in_solver(b, inputs, n)
    assert taken == n
    assert log_a == log_b
    assert end_of(a) == end_of(b)
    # the plant goes on as after the loop (the solver is not left stopped or on another step)
    assert stepped(a, inputs, 3) == stepped(b, inputs, 3)
    assert a.finish_flight() == b.finish_flight() and end_of(a) == end_of(b)


def test_the_outcomes_are_those_the_cases_name():
    status = {}
    for name, (config, kw) in CASES.items():
        plant = ArmPlant(config)
        plant.run_samples(170, lambda k, i=demo_inputs(config, **kw): i(plant, k))
        status[name] = plant.flight_result().status
    assert status["ideal encoders, release at the sample"] == "hit"
    assert status["landed before the plane"] == "landed"
    assert status["thrown away from the plane"] == "away"
    assert status["timeout"] == "timeout"
    assert status["never released"] == "held"


def test_a_chunk_of_two_samples_and_a_stop_from_the_callback():
    config = PlantConfig(encoder_counts_per_rev=2**17, release_latency_s=0.002)

    def until_60(plant, k):        # a swing up with a gravity feed-forward, released at chunk 30
        if k == 60:
            return None
        y = plant.sensors()
        return (4.5 * math.cos(y[0]) + 0.8, 1.74 * math.cos(y[1]) + 0.3 - 0.05 * y[3], k >= 30,
                0.0071 if k == 30 else 0.0)    # a delay within the 12 ms chunk
    a, b = ArmPlant(config), ArmPlant(config)
    log_a = stepped(a, until_60, 100, h=0.012)
    log_b, taken = in_solver(b, until_60, 100, h=0.012)
    assert taken == 60 and len(log_a) == 61 and b.flight_result().release_time is not None
    assert log_a == log_b and end_of(a) == end_of(b)


def test_after_an_advance_with_another_step_it_takes_the_plant_s_step_as_step_does():
    config = PlantConfig()
    inputs = demo_inputs(config)
    a, b = ArmPlant(config), ArmPlant(config)
    for p in (a, b):
        p.advance((4.0, 1.0), 0.005)         # 5 steps of 1 ms
    assert stepped(a, inputs, 40) == in_solver(b, inputs, 40)[0]
    assert end_of(a) == end_of(b)


def test_a_runaway_is_the_same_plant_error_at_the_same_chunk():
    config = PlantConfig()

    def inputs(plant, k):
        return (2.0e4, -2.0e4, False, 0.0) if k >= 3 else (4.0, 1.5, False, 0.0)
    a, b = ArmPlant(config), ArmPlant(config)
    with pytest.raises(PlantError) as ea:
        stepped(a, inputs, 50)
    with pytest.raises(PlantError) as eb:
        in_solver(b, inputs, 50)
    assert str(ea.value) == str(eb.value) and "ran away" in str(eb.value)
    assert end_of(a)[0] == end_of(b)[0] and a.state() == b.state()
    with pytest.raises(PlantError, match="reset"):
        b.run_samples(1, lambda k: (0.0, 0.0, False, 0.0))


def test_an_error_of_the_callback_stops_at_that_chunk_and_the_plant_goes_on():
    config = PlantConfig()
    inputs = demo_inputs(config)

    class Stop(Exception):
        pass

    def failing(plant, k):
        if k == 20:
            raise Stop("at 20")
        return inputs(plant, k)
    a, b = ArmPlant(config), ArmPlant(config)
    stepped(a, inputs, 20)
    with pytest.raises(Stop, match="at 20"):
        in_solver(b, failing, 50)
    assert end_of(a) == end_of(b)
    assert stepped(a, inputs, 10) == in_solver(b, inputs, 10)[0]   # and on from there alike
    with pytest.raises(KeyboardInterrupt):                          # not only Exception
        b.run_samples(5, lambda k: (_ for _ in ()).throw(KeyboardInterrupt()) if k == 2 else (0.0, 0.0, False, 0.0))


@pytest.mark.parametrize("u, words", [
    ((math.nan, 1.0, False, 0.0), "tau"),
    ((1.0, math.inf, False, 0.0), "tau"),
    (("1", 1.0, False, 0.0), None),
    ((1.0, 1.0, True, 0.006), "release_delay"),
    ((1.0, 1.0, True, -0.001), "release_delay"),
    ((1.0, 1.0, True, math.nan), "release_delay"),
])
def test_bad_inputs_of_a_chunk_are_refused_as_step_refuses_them(u, words):
    plant = ArmPlant(PlantConfig())
    try:
        plant.step(u[:2], u[2], release_delay=u[3])
        expected = None
    except ValueError as exc:
        expected = str(exc)
    plant = ArmPlant(PlantConfig())
    calls = []

    def on_sample(k):
        calls.append(k)
        return (1.0, 1.0, False, 0.0) if k < 4 else u
    if expected is None:
        assert plant.run_samples(6, on_sample) == 6
        return
    with pytest.raises(ValueError) as exc:
        plant.run_samples(6, on_sample)
    assert str(exc.value) == expected and words in expected
    assert calls == [0, 1, 2, 3, 4] and plant.t == pytest.approx(4 * 0.006, abs=1e-15)


@pytest.mark.parametrize("n", [-1, 1.5, True, "3", None, 10**9])
def test_a_bad_number_of_samples_is_refused_naming_it(n):
    plant = ArmPlant(PlantConfig())
    with pytest.raises(ValueError, match="n_samples") as exc:
        plant.run_samples(n, lambda k: (0.0, 0.0, False, 0.0))
    assert "allowed" in str(exc.value)


def test_a_bad_chunk_is_refused_as_step_refuses_it():
    plant = ArmPlant(PlantConfig())
    with pytest.raises(ValueError, match="step: h = 0.005"):
        plant.run_samples(3, lambda k: (0.0, 0.0, False, 0.0), 0.005)


def test_nothing_is_stepped_for_zero_samples_or_a_stop_before_the_first():
    plant = ArmPlant(PlantConfig())
    before = end_of(plant)
    assert plant.run_samples(0, lambda k: 1 / 0) == 0
    assert plant.run_samples(5, lambda k: None) == 0
    assert end_of(plant) == before


@pytest.mark.parametrize("counts", [0, 2**17])
def test_the_noise_drawn_in_blocks_is_the_sequence_of_single_draws(counts):
    """ArmPlant._normal draws NOISE_BLOCK normals at a time (and the sensors' hot path takes four
    of them inline): over several blocks the readings equal those built from one draw of the
    same generator per reading, in the order theta1, phi_m2 and their readings a window ago."""
    import numpy as np
    sd, seed = 1e-5, 11
    config = PlantConfig(encoder_noise_rad=sd, encoder_noise_seed=seed, encoder_counts_per_rev=counts)
    noisy = ArmPlant(config)
    clean = ArmPlant(dataclasses.replace(config, encoder_noise_rad=0.0, encoder_counts_per_rev=0))
    rng = np.random.default_rng(seed)
    w, i = config.encoder_rate_window_s, clean._iq
    quantum = 2 * math.pi / counts if counts else 0.0

    def read(x):
        x = x + sd * rng.standard_normal()
        return math.floor(x / quantum) * quantum if quantum else x
    for k in range(201):                      # 804 draws: more than three blocks
        if k:
            noisy.step((4.5, 1.7))
            clean.step((4.5, 1.7))
        q, v, a = clean._q, clean._v, clean._sd.GetODE2Coordinates_tt()
        th1, phi = q[i], q[i] + q[i + 2]
        hw = 0.5 * w * w
        p1 = th1 - v[i] * w + a[i] * hw if k else th1      # at rest (reset): the same angle
        p2 = phi - (v[i] + v[i + 2]) * w + (a[i] + a[i + 2]) * hw if k else phi
        m1, m2 = read(th1), read(phi)
        n1, n2 = read(p1), read(p2)
        assert noisy.sensors() == (m1, m2, (m1 - n1) / w, (m2 - n2) / w)


@pytest.mark.parametrize("call", ["step", "advance", "reset", "configure", "finish_flight", "run_samples"])
def test_stepping_the_plant_from_inside_on_sample_is_refused_and_ends_the_run(call):
    plant = ArmPlant(PlantConfig())
    calls = {"step": lambda: plant.step((0.0, 0.0)), "advance": lambda: plant.advance((0.0, 0.0), 0.001),
             "reset": plant.reset, "configure": lambda: plant.configure(PlantConfig()),
             "finish_flight": plant.finish_flight,
             "run_samples": lambda: plant.run_samples(1, lambda k: (0.0, 0.0, False, 0.0))}

    def on_sample(k):
        if k == 3:
            calls[call]()
        return (4.5, 1.7, False, 0.0)
    with pytest.raises(RuntimeError, match=f"ArmPlant.{'step' if call in ('advance', 'finish_flight') else call} "
                                           "is not allowed inside run_samples' on_sample"):
        plant.run_samples(10, on_sample)
    assert plant.t == pytest.approx(3 * 0.006, abs=1e-15)
    plant.step((4.5, 1.7))                   # usable again after the run
    assert plant.t == pytest.approx(4 * 0.006, abs=1e-15)
