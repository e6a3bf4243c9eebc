"""The plant chooses its own numerics (plant/numerics.py): the internal RK4 step and the friction
band, from the physics, with the reason; a given value is honoured and checked; only what no step
within the bound of 1000 per sample can simulate is refused."""

import math

import pytest

from plant import ArmPlant, Disturbance, PlantConfig
from plant_helpers import pd_throw
from plant.numerics import MAX_STEPS_PER_SAMPLE, V_REG_CAP, V_REG_FLOOR, inverse_mass_rates


def test_disturbed_friction_above_what_the_fixed_band_allowed_is_simulated():
    """Reproduces the refusal of a physically reasonable plant: elbow Coulomb friction 0.2 N m
    with the disturbance model's +-20 % was refused by the old fixed numerics (0.5 ms, band
    0.025 rad/s allow at most 0.226 N m). Now every one of 10 disturbed throws is accepted, each
    band is what its friction needs at the chosen step (the criterion met with equality, or the
    floor), and the demo throw still hits."""
    cfgs = Disturbance().configs(PlantConfig(elbow_coulomb_Nm=0.2), 10, seed=1)
    assert max(c.elbow_coulomb_Nm for c in cfgs) > 0.226
    for c in cfgs:
        plant = ArmPlant(c)
        n = plant.numerics
        h, minv = n.internal_step_s, inverse_mass_rates(c)[1]
        need = c.elbow_coulomb_Nm / (0.5 / (h * minv) - c.elbow_viscous_Nms_per_rad)
        assert n.friction_regularisation_rad_per_s == pytest.approx(max(need, V_REG_FLOOR),
                                                                    rel=1e-12)
        assert V_REG_FLOOR <= n.friction_regularisation_rad_per_s <= V_REG_CAP
    assert pd_throw(ArmPlant(cfgs[0]))[0].status == "hit"


def test_default_numerics_are_a_fifth_of_the_sample_and_the_band_the_elbow_needs():
    """Paper robot: belt mode 39.26 Hz, so f Ts / 0.05 = 4.7 and the largest divisor of 6 ms
    with f h <= 0.05 is Ts/5 = 1.2 ms (f h = 0.047). At 1.2 ms the elbow's Coulomb friction
    (0.1 N m, viscous 0.05, (M^-1)_elbow = 110.07) needs v_reg = 0.1 / (0.5 / (1.2e-3 * 110.07)
    - 0.05) = 0.02677 rad/s, just above the floor of 0.025. describe() is one line."""
    n = ArmPlant().numerics
    assert n.steps_per_sample == 5 and n.internal_step_s == pytest.approx(0.0012, rel=1e-15)
    assert n.belt_mode_hz == pytest.approx(39.26, abs=0.01)
    assert n.friction_regularisation_rad_per_s == pytest.approx(0.02677, abs=1e-5)
    assert n.step_automatic and n.regularisation_automatic
    line = n.describe()
    assert "\n" not in line and "1.2 ms" in line and "elbow_coulomb_Nm" in line


@pytest.mark.parametrize("k,steps,band", [
    (80.0, 3, 0.04502),    # 17.56 Hz: 2.1 -> 3 steps of 2 ms; the elbow needs 0.045 rad/s there
    (600.0, 6, 0.025),     # 48.08 Hz: 5.8 -> 6 steps of 1 ms; 0.0223 needed: the floor
    (2500.0, 12, 0.025),   # 98.15 Hz: 11.8 -> 12 steps of 0.5 ms; the floor
])
def test_numerics_follow_the_belt_stiffness(k, steps, band):
    """Steps per sample = the smallest divisor count n >= f_belt Ts / 0.05; the band as above."""
    n = ArmPlant(PlantConfig(belt_stiffness_Nm_per_rad=k)).numerics
    assert n.steps_per_sample == steps
    assert n.steps_per_sample == math.ceil(n.belt_mode_hz * 0.006 / 0.05)
    assert n.friction_regularisation_rad_per_s == pytest.approx(band, abs=1e-5)


@pytest.mark.parametrize("k", [400.0, 80.0, 600.0, 2500.0])
def test_automatic_step_moves_the_hit_height_by_under_20_micrometres(k):
    """The demo throw at the automatic step against a fine reference (0.1 ms, 60 steps per
    sample) with the same friction band, so only the integration differs. Measured: 7.8e-7 m
    (k = 400, 1.2 ms), 5.9e-6 m (80, 2 ms), 4.6e-7 m (600, 1 ms), 8.8e-6 m (2500, 0.5 ms);
    the bound 2e-5 m is three orders of magnitude below the centimetre target errors and the
    5.4 cm one sample of release timing moves the hit."""
    auto = ArmPlant(PlantConfig(belt_stiffness_Nm_per_rad=k))
    band = auto.numerics.friction_regularisation_rad_per_s
    fine = ArmPlant(PlantConfig(belt_stiffness_Nm_per_rad=k, internal_step_s=0.0001,
                                friction_regularisation_rad_per_s=band))
    ra, rb = pd_throw(auto)[0], pd_throw(fine)[0]
    assert ra.status == rb.status == "hit"
    assert abs(ra.y_hit - rb.y_hit) < 2e-5


def test_given_step_and_band_are_honoured():
    n = ArmPlant(PlantConfig(internal_step_s=0.0005)).numerics
    assert (n.internal_step_s, n.steps_per_sample) == (0.0005, 12) and not n.step_automatic
    assert n.friction_regularisation_rad_per_s == V_REG_FLOOR and n.regularisation_automatic
    n = ArmPlant(PlantConfig(friction_regularisation_rad_per_s=0.03)).numerics
    assert n.friction_regularisation_rad_per_s == 0.03 and not n.regularisation_automatic
    assert n.steps_per_sample == 5  # 0.03 >= the 0.02677 needed at 1.2 ms
    # a given band narrower than 1.2 ms allows: the step is made smaller instead (Ts/6 = 1 ms
    # needs 0.0223 rad/s)
    n = ArmPlant(PlantConfig(friction_regularisation_rad_per_s=0.025)).numerics
    assert n.steps_per_sample == 6 and "friction_regularisation_rad_per_s" in n.reason


def test_friction_that_would_need_a_band_above_the_cap_gets_a_smaller_step():
    """Elbow Coulomb 1 N m: at 1.2 ms it would need a band of 0.27 rad/s, wider than the cap of
    0.1 rad/s that keeps the friction a friction; the smallest n with a band <= 0.1 is 14
    (0.4286 ms, band 0.0948), and the reason names the friction."""
    n = ArmPlant(PlantConfig(elbow_coulomb_Nm=1.0)).numerics
    assert n.steps_per_sample == 14
    assert n.friction_regularisation_rad_per_s == pytest.approx(0.0948, abs=1e-4)
    assert "elbow_coulomb_Nm" in n.reason


def test_a_belt_no_step_within_the_bound_can_resolve_is_refused_naming_the_stiffness():
    """k = 1e8 N m/rad: belt mode 19.6 kHz needs h <= 2.55 us, more than 1000 steps per 6 ms
    sample. The largest stiffness 1000 steps resolve: k (0.05 / (6 us * 19630 Hz))^2 = 1.8e7."""
    with pytest.raises(ValueError, match=r"PlantConfig.belt_stiffness_Nm_per_rad = 100000000.0 "
                                         r"demands more than 1000 internal steps per sample.*"
                                         r"allowed: \[1, 1.802e\+07\] N m/rad") as e:
        ArmPlant(PlantConfig(belt_stiffness_Nm_per_rad=1e8))
    assert "19630" in str(e.value)
    assert ArmPlant(PlantConfig(belt_stiffness_Nm_per_rad=1.7e7)).numerics.steps_per_sample \
        <= MAX_STEPS_PER_SAMPLE
