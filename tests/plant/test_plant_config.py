"""Configuration contract: bad values refused early with the parameter's name, value and range;
files round-trip."""


import pytest

from plant import ArmPlant, PlantConfig, belt_mode_hz


@pytest.mark.parametrize("name,value", [
    ("link1_mass_kg", 0.0), ("link2_mass_kg", -1.0), ("link1_length_m", 0.0),
    ("link2_length_m", -0.3), ("rotor1_inertia_kgm2", 0.0), ("rotor2_inertia_kgm2", -0.01),
    ("link1_inertia_com_kgm2", -1e-3), ("belt_stiffness_Nm_per_rad", 0.0),
    ("belt_damping_Nms_per_rad", -0.1), ("object_mass_kg", 0.0), ("hand_mass_kg", -0.1),
    ("shoulder_coulomb_Nm", -0.1), ("elbow_viscous_Nms_per_rad", -1.0),
    ("release_latency_s", -0.001), ("internal_step_s", -0.0005), ("link1_com_m", 0.5),
    ("link2_mass_kg", float("nan")), ("encoder_counts_per_rev", -5),
])
def test_bad_value_raises_valueerror_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=name) as e:
        ArmPlant(PlantConfig(**{name: value}))
    assert "allowed" in str(e.value)


def test_internal_step_must_divide_the_chunk():
    with pytest.raises(ValueError,
                       match="internal_step_s.*0 .automatic. or a divisor of sample_period_s"):
        PlantConfig(internal_step_s=0.0007).validate()


def test_a_given_step_that_cannot_resolve_the_belt_mode_is_refused():
    """Criterion f_belt * h_int <= 0.05 (>= 20 RK4 steps per period). k = 400 gives 39.3 Hz
    (0.0196 at 0.5 ms, accepted); k = 4000 gives 124 Hz (0.062 at a given 0.5 ms, refused, and
    the message gives the stiffness that step allows: 400 (0.05 / 0.0196)^2 = 2600 N m/rad);
    k = 4000 with 0.25 ms (0.031) or with the automatic step is accepted."""
    assert belt_mode_hz(PlantConfig()) == pytest.approx(39.26, abs=0.05)
    with pytest.raises(ValueError, match=r"belt_stiffness_Nm_per_rad = 4000.0.*124.2 Hz.*"
                                         r"allowed: \[1, 2595\] N m/rad"):
        PlantConfig(belt_stiffness_Nm_per_rad=4000.0, internal_step_s=0.0005).validate()
    PlantConfig(belt_stiffness_Nm_per_rad=4000.0, internal_step_s=0.00025).validate()
    assert ArmPlant(PlantConfig(belt_stiffness_Nm_per_rad=4000.0)).numerics.internal_step_s \
        == pytest.approx(0.006 / 15)  # 124.2 Hz * 6 ms / 0.05 = 14.9: 15 steps per sample


def test_a_given_friction_band_too_sharp_for_a_given_step_is_refused():
    with pytest.raises(ValueError, match="friction_regularisation_rad_per_s = 0.001.*"
                                         "needs a band >= 0.0111 rad/s"):
        PlantConfig(friction_regularisation_rad_per_s=0.001, internal_step_s=0.0005).validate()


def test_nan_torque_and_bad_chunk_are_refused_at_step():
    plant = ArmPlant()
    with pytest.raises(ValueError, match="tau"):
        plant.step((float("nan"), 0.0))
    with pytest.raises(ValueError, match="h = 0.0052"):
        plant.step((0.0, 0.0), h=0.0052)
    with pytest.raises(ValueError, match="h = -0.006"):
        plant.step((0.0, 0.0), h=-0.006)
    assert plant.t == 0.0  # nothing was advanced


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_config_file_round_trip(tmp_path, suffix):
    c = PlantConfig(belt_stiffness_Nm_per_rad=350.5, air_drag=True, encoder_counts_per_rev=4096,
                    release_latency_s=0.002)
    path = tmp_path / ("plant" + suffix)
    c.save(path)
    assert PlantConfig.load(path) == c


def test_unknown_key_in_file_is_refused(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[plant]\nbelt_stifness = 3.0\n")
    with pytest.raises(ValueError, match="belt_stifness"):
        PlantConfig.load(path)


@pytest.mark.parametrize("step, steps", [(1e-8, 600000), (1e-7, 60000), (3e-6, 2000)])
def test_a_given_internal_step_below_a_thousandth_of_the_sample_is_refused(step, steps):
    """A given internal step makes Ts / h RK4 steps per sample; more than 1000 (h < 6 us at 6 ms)
    would make a throw take minutes (1e-7 s: about 70 s) or fail in it, so it is refused at
    configuration naming the step, the steps it would take and the allowed range."""
    with pytest.raises(ValueError) as e:
        PlantConfig(internal_step_s=step).validate()
    text = str(e.value)
    assert f"PlantConfig.internal_step_s = {step!r} is out of range" in text
    assert f"gives {steps} internal steps per sample" in text
    assert "allowed: 0 (automatic) or a divisor of sample_period_s in [6e-06, 0.006] s" in text


def test_the_smallest_given_internal_step_is_accepted():
    n = ArmPlant(PlantConfig(internal_step_s=6e-6)).numerics
    assert n.steps_per_sample == 1000 and not n.step_automatic


@pytest.mark.parametrize("k", [1e-9, 1e-3, 0.5, 0.999])
def test_a_belt_softer_than_1_N_m_per_rad_is_refused(k):
    """Below 1 N m/rad the belt cannot hold link 2 against gravity and motor 2 spins up unopposed
    until the state runs away in the first samples (1e-9: at 6 ms); refused at configuration."""
    with pytest.raises(ValueError, match=rf"PlantConfig.belt_stiffness_Nm_per_rad = {k!r} is out of range; "
                                         r"allowed: \[1, 1e\+09\] N m/rad"):
        PlantConfig(belt_stiffness_Nm_per_rad=k).validate()
    PlantConfig(belt_stiffness_Nm_per_rad=1.0).validate()
