"""The disturbance mechanisms of the paper-robot profile (examples/paper_robot.toml): the gripper's
release kick and the friction warm-up drift. Off by default, and then every draw and every throw is
what it was before them; on, each has the effect its documentation states."""

import dataclasses
import math

import numpy as np
import pytest

from plant import ArmPlant, ConfigError, Disturbance, PlantConfig
from plant_helpers import pd_throw

G = 9.81


def _old_draws(rng, d=Disturbance()):
    """The realisation as the model drew it before the two mechanisms existed, written out: four
    uniform friction factors, a clipped normal payload factor, a clipped normal latency, the
    encoder-noise seed, in this order."""
    s = d.friction_spread_rel
    f = rng.uniform(1.0 - s, 1.0 + s, size=4)
    m = 1.0 + d.payload_mass_sd_rel * float(np.clip(rng.standard_normal(), -3.0, 3.0))
    lat = d.latency_mean_s + d.latency_sd_s * float(rng.standard_normal())
    lat = float(np.clip(lat, 0.0, d.latency_mean_s + 3.0 * d.latency_sd_s))
    return [float(x) for x in f] + [m, lat, int(rng.integers(0, 2**31 - 1))]


def _fields(r):
    return [r.shoulder_viscous_factor, r.shoulder_coulomb_factor, r.elbow_viscous_factor,
            r.elbow_coulomb_factor, r.object_mass_factor, r.release_latency_s, r.encoder_noise_seed]


def _hit_from_release(state, c: PlantConfig) -> float:
    """y at the mark plane of a drag-free flight from the release state (x, y, x', y')."""
    x, y, vx, vy = state
    t = (c.target_x_m - x) / vx
    return y + vy * t - 0.5 * G * t * t


@pytest.mark.parametrize("seed", [0, 1, 7, 12345])
def test_defaults_draw_exactly_what_was_drawn_before(seed):
    """Bit for bit (==, no tolerance): with both mechanisms off the draw order and values are
    unchanged, and the realisation leaves the kick at its default 0."""
    new = Disturbance().sample(np.random.default_rng(seed))
    assert _fields(new) == _old_draws(np.random.default_rng(seed))
    assert new.release_kick_x_m_per_s is None and new.release_kick_y_m_per_s is None
    cfg = new.apply(PlantConfig())
    assert cfg.release_kick_x_m_per_s == 0.0 and cfg.release_kick_y_m_per_s == 0.0


def test_the_kick_is_drawn_last_and_leaves_the_other_draws_alone():
    a = Disturbance().sample(np.random.default_rng(4))
    b = Disturbance(release_kick_sd_m_per_s=0.3).sample(np.random.default_rng(4))
    assert _fields(a) == _fields(b)
    assert b.release_kick_x_m_per_s != 0.0 and b.release_kick_y_m_per_s != 0.0


def test_kick_draws_have_the_documented_spread():
    """4000 draws of sd 0.2 m/s: each component's sample mean within 3 standard errors
    (3 * 0.2 / sqrt(4000) = 9.5 mm/s) of 0, its sample sd within 4 % of 0.2 (3 standard errors of
    a sample sd, 3 / sqrt(2 * 4000) = 3.4 %, plus the clipping at 3 sd, which lowers the sd by
    0.15 %), x and y uncorrelated (|r| < 3 / sqrt(4000) = 0.047), every value within 3 sd."""
    d = Disturbance(release_kick_sd_m_per_s=0.2)
    rng = np.random.default_rng(21)
    k = np.array([[r.release_kick_x_m_per_s, r.release_kick_y_m_per_s]
                  for r in (d.sample(rng) for _ in range(4000))])
    assert np.all(np.abs(k.mean(axis=0)) < 3 * 0.2 / math.sqrt(4000))
    assert k.std(axis=0, ddof=1) == pytest.approx([0.2, 0.2], rel=0.04)
    assert abs(np.corrcoef(k.T)[0, 1]) < 3 / math.sqrt(4000)
    assert np.abs(k).max() <= 3 * 0.2 + 1e-15


@pytest.mark.parametrize("latency", [0.0, 0.0007])
def test_kick_adds_to_the_objects_release_velocity_only(latency):
    """The same demo throw with and without a kick of (0.3, -0.2) m/s (on the grid, and with a
    latency that puts the release between grid points): the arm's motion before the release is the
    same, so the release position is identical (==) and the object's velocity differs by the kick
    (to rounding, 1e-12 m/s)."""
    base = dataclasses.replace(PlantConfig(), release_latency_s=latency)
    kicked = dataclasses.replace(base, release_kick_x_m_per_s=0.3, release_kick_y_m_per_s=-0.2)
    r0, _ = pd_throw(ArmPlant(base))
    r1, _ = pd_throw(ArmPlant(kicked))
    assert r0.status == r1.status == "hit"
    assert r1.release_time == r0.release_time
    assert r1.release_state[:2] == r0.release_state[:2]
    assert r1.release_state[2] - r0.release_state[2] == pytest.approx(0.3, abs=1e-12)
    assert r1.release_state[3] - r0.release_state[3] == pytest.approx(-0.2, abs=1e-12)


@pytest.mark.parametrize("kick", [(0.0, 0.1), (0.0, -0.25), (0.2, 0.0), (-0.15, 0.1)])
def test_kick_moves_the_hit_as_the_parabola_says(kick):
    """The hit moves by what the drag-free parabola from the two release states says, to 2e-6 m
    (each hit is the plant's parabola to 1e-6 m, tests/plant/test_plant_flight.py). For a vertical kick
    that is -t_f * dv_y on the error exactly (~0.5 m per m/s at the mark)."""
    c0 = PlantConfig()
    c1 = dataclasses.replace(c0, release_kick_x_m_per_s=kick[0], release_kick_y_m_per_s=kick[1])
    r0, _ = pd_throw(ArmPlant(c0))
    r1, _ = pd_throw(ArmPlant(c1))
    predicted = _hit_from_release(r1.release_state, c1) - _hit_from_release(r0.release_state, c0)
    assert r1.y_hit - r0.y_hit == pytest.approx(predicted, abs=2e-6)
    if kick[0] == 0.0:
        x, _, vx, _ = r0.release_state
        t_f = (c0.target_x_m - x) / vx
        assert r1.target_error - r0.target_error == pytest.approx(-t_f * kick[1], abs=2e-6)


def test_configure_takes_the_kick_like_a_new_plant():
    """A reused plant (configure, as the runner's workers do) gives the throw of a new one (==)."""
    kicked = dataclasses.replace(PlantConfig(), release_kick_x_m_per_s=-0.1, release_kick_y_m_per_s=0.2)
    plant = ArmPlant(PlantConfig())
    pd_throw(plant)
    plant.configure(kicked)
    assert pd_throw(plant)[0] == pd_throw(ArmPlant(kicked))[0]


def test_friction_drift_multiplies_the_factors_of_throw_i_by_the_ith_power():
    """(1 + d)^i on each of the four friction factors, the same rng draw otherwise: -5 %/throw
    leaves 0.95^9 = 63.0 % of throw 0's friction at throw 9 (relative 1e-15: one rounding)."""
    d = Disturbance(friction_drift_per_throw_rel=-0.05)
    first = d.sample(np.random.default_rng(8), throw=0)
    for i in (1, 4, 9):
        r = d.sample(np.random.default_rng(8), throw=i)
        for a, b in zip(_fields(r)[:4], _fields(first)[:4]):
            assert a == pytest.approx(b * 0.95 ** i, rel=1e-15)
        assert _fields(r)[4:] == _fields(first)[4:]
    assert _fields(first) == _fields(Disturbance().sample(np.random.default_rng(8)))
    base = PlantConfig()
    cfg = d.sample(np.random.default_rng(8), throw=9).apply(base)
    assert cfg.elbow_coulomb_Nm == pytest.approx(base.elbow_coulomb_Nm * first.elbow_coulomb_factor
                                                 * 0.95 ** 9, rel=1e-15)


def test_configs_give_each_throw_its_index():
    base = PlantConfig()
    drift = Disturbance(friction_drift_per_throw_rel=0.02, friction_spread_rel=0.0)
    cfgs = drift.configs(base, 5, seed=3)
    assert [c.shoulder_viscous_Nms_per_rad for c in cfgs] == pytest.approx(
        [base.shoulder_viscous_Nms_per_rad * 1.02 ** i for i in range(5)], rel=1e-15)


@pytest.mark.parametrize("throw", [None, -1, 1.0, True, "3"])
def test_friction_drift_without_a_valid_throw_index_is_refused(throw):
    with pytest.raises(ValueError, match=r"throw = .*friction_drift_per_throw_rel = -0\.03"):
        Disturbance(friction_drift_per_throw_rel=-0.03).sample(np.random.default_rng(0), throw=throw)


def test_without_drift_the_throw_index_changes_nothing():
    a = Disturbance(release_kick_sd_m_per_s=0.1).sample(np.random.default_rng(5))
    b = Disturbance(release_kick_sd_m_per_s=0.1).sample(np.random.default_rng(5), throw=7)
    assert a == b


@pytest.mark.parametrize("name, value, allowed", [
    ("release_kick_sd_m_per_s", -0.1, r"\[0, 2\] m/s"), ("release_kick_sd_m_per_s", 2.5, r"\[0, 2\] m/s"),
    ("release_kick_sd_m_per_s", math.nan, r"finite number"), ("release_kick_sd_m_per_s", True, r"finite number"),
    ("friction_drift_per_throw_rel", 0.2, r"\[-0\.1, 0\.1\] per throw"),
    ("friction_drift_per_throw_rel", "0.01", r"finite number")])
def test_bad_disturbance_values_are_refused_naming_field_value_range(name, value, allowed):
    with pytest.raises(ConfigError, match=rf"Disturbance\.{name} = .*allowed: .*{allowed}"):
        Disturbance(**{name: value})
    with pytest.raises(ConfigError, match=rf"Disturbance\.{name}"):
        Disturbance.from_dict({name: value})


@pytest.mark.parametrize("name", ["release_kick_x_m_per_s", "release_kick_y_m_per_s"])
@pytest.mark.parametrize("value", [10.5, -11.0, math.inf, False])
def test_bad_kicks_are_refused_naming_field_value_range(name, value):
    with pytest.raises(ConfigError, match=rf"PlantConfig\.{name} = .*allowed: .*(\[-10, 10\] m/s|finite)"):
        PlantConfig.from_dict({name: value})
