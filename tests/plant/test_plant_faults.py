"""Faults the plant catches: a runaway or non-finite state, a chunk too long to step, settings of
the wrong type or outside their range (all of a table reported at once)."""

import math

import pytest

from plant import ArmPlant, ConfigError, Disturbance, PlantConfig, PlantError, rigid_parameters
from plant.arm import MAX_CHUNK_S
from plant_helpers import pd_throw


def test_a_torque_of_1e6_Nm_is_a_plant_error_naming_time_torque_and_state():
    """1e6 N m on link 1 (inertia 0.134 kg m^2) would accelerate it at 7e6 rad/s^2: RK4 at
    1.2 ms diverges to NaN within the first chunk. That is a PlantError (a RuntimeError) from
    the plant, not a NaN sensor value that a controller would be blamed for; the flight result
    so far is kept, a further step refuses, and reset() starts afresh."""
    plant = ArmPlant()
    with pytest.raises(PlantError, match=r"ArmPlant: the state became non-finite at t = 0.006 s "
                                         r"under tau = \(1000000.0, 0.0\) N m: theta1 = nan") as e:
        plant.step((1e6, 0.0))
    assert isinstance(e.value, RuntimeError) and "allowed: joint rates <=" in str(e.value)
    assert plant.flight_result().status == "held"
    with pytest.raises(PlantError, match="reset"):
        plant.step((0.0, 0.0))
    plant.reset()
    assert pd_throw(plant)[0].status == "hit"


def test_a_finite_runaway_is_refused_once_a_joint_turns_faster_than_the_step_resolves():
    """300 N m on link 1: ~2000 rad/s^2, so the arm passes 0.25 rad per internal step (208 rad/s
    at 1.2 ms) after about 0.1 s; RK4's results are no longer a solution there. The error comes
    at the first chunk end beyond the bound, with finite numbers in the message."""
    plant = ArmPlant()
    bound = 0.25 / plant.numerics.internal_step_s
    assert bound == pytest.approx(208.33, abs=0.01)
    with pytest.raises(PlantError, match=r"ran away at t = .* 208.3 rad/s") as e:
        for _ in range(40):
            plant.step((300.0, 0.0))
    assert "nan" not in str(e.value)


def test_the_throw_stays_far_below_the_runaway_bound():
    """The demo throw's joints reach ~20 rad/s, a tenth of the bound: the check never fires."""
    plant = ArmPlant()
    r, trace = pd_throw(plant, record=True)
    assert r.status == "hit"
    assert max(max(abs(s.omega1), abs(s.omega2), abs(s.rotor2_rate)) for s in trace) < 40.0


def test_a_chunk_longer_than_60_s_is_refused_at_once_naming_h():
    plant = ArmPlant()
    h = plant.numerics.internal_step_s
    for bad in (1e4, MAX_CHUNK_S + h, float("inf")):
        with pytest.raises(ValueError, match=r"step: h = .* allowed: a multiple of the internal "
                                             r"step 0.0012 s .* in \[0.0012, 60\] s"):
            plant.step((0.0, 0.0), h=bad)
    assert plant.t == 0.0


def test_finish_flight_is_bounded_by_latency_and_flight_time():
    """A flight that never reaches the plane nor the floor ends as 'timeout' after
    flight_time_max_s; finish_flight returns within latency + flight time + 2 chunks."""
    cfg = PlantConfig(target_x_m=-1000.0, floor_y_m=-1e4, flight_time_max_s=1.0,
                      release_latency_s=0.1)
    plant = ArmPlant(cfg)
    p = rigid_parameters(cfg)
    plant.step((p["Mg1"], p["Mg2"]), release=True)
    r = plant.finish_flight()
    # released at rest: whichever sign its residual speed (~1e-15 m/s) has, it never gets there
    assert r.status in ("away", "timeout") and r.end_t - r.release_time == pytest.approx(1.0, abs=0.007)
    assert plant.t <= 0.006 + 0.1 + 1.0 + 2 * 0.006 + 1e-9


# --- strict settings ---------------------------------------------------------------------------

@pytest.mark.parametrize("name,value,allowed", [
    ("link1_length_m", True, r"a finite number in \(0, 10\] m"),
    ("link1_length_m", "0.3", r"a finite number in \(0, 10\] m"),
    ("encoder_counts_per_rev", True, r"an integer in \[0, 281474976710656\]"),
    ("encoder_counts_per_rev", 4096.0, r"an integer in \[0, 281474976710656\]"),
    ("encoder_noise_seed", -1, r"\[0, 9223372036854775807\]"),
    ("air_drag", "no", r"true or false"),
    ("air_drag", 1, r"true or false"),
    ("link1_mass_kg", 1e4, r"\(0, 1000\] kg"),
    ("belt_stiffness_Nm_per_rad", 1e10, r"\[1, 1e\+09\] N m/rad"),
    ("belt_stiffness_Nm_per_rad", 1e-9, r"\[1, 1e\+09\] N m/rad"),
    ("flight_time_max_s", 100.0, r"\(0, 60\] s"),
    ("sample_period_s", 2.0, r"\(0, 1\] s"),
    ("release_latency_s", 1.5, r"\[0, 1\] s"),
    ("object_mass_kg", float("inf"), r"a finite number"),
])
def test_a_wrong_kind_or_out_of_range_value_is_refused_naming_field_value_and_range(
        name, value, allowed):
    with pytest.raises(ConfigError, match=rf"PlantConfig.{name} = {value!r} is .*allowed: "
                                          rf"{allowed}"):
        PlantConfig.from_dict({name: value})
    with pytest.raises(ConfigError, match=rf"PlantConfig.{name}"):
        ArmPlant(PlantConfig(**{name: value}))


def test_every_problem_of_a_table_is_reported_at_once():
    """Four problems (an unknown key, a bool length, a string flag, a float count): one
    ConfigError whose .errors has four entries, each naming its field."""
    d = {"belt_stifness": 3.0, "link1_length_m": True, "air_drag": "no",
         "encoder_counts_per_rev": 4096.0, "link2_length_m": 0.3}
    with pytest.raises(ConfigError) as e:
        PlantConfig.from_dict(d)
    errs = e.value.errors
    assert len(errs) == 4 and isinstance(e.value, ValueError)
    for key, err in zip(("belt_stifness", "link1_length_m", "air_drag", "encoder_counts_per_rev"),
                        errs):
        assert key in err
    assert str(e.value).startswith("4 invalid settings")


def test_disturbance_settings_are_strict_and_reported_together():
    """latency_sd_s = "0.001" was a TypeError traceback; now one ConfigError with every problem."""
    with pytest.raises(ConfigError) as e:
        Disturbance.from_dict({"latency_sd_s": "0.001", "enabled": "no",
                               "encoder_counts_per_rev": True, "frictoin_spread_rel": 0.1})
    errs = e.value.errors
    assert len(errs) == 4
    assert any("Disturbance.latency_sd_s = '0.001' is invalid; allowed: a finite number in "
               "[0, 0.05] s" in x for x in errs)
    assert any("Disturbance.enabled = 'no'" in x for x in errs)
    assert any("'frictoin_spread_rel'" in x for x in errs)
    with pytest.raises(ConfigError, match="latency_sd_s"):
        Disturbance(latency_sd_s="0.001")
    assert Disturbance.from_dict({"latency_sd_s": 0.001}) == Disturbance(latency_sd_s=0.001)


def test_numerics_refusal_is_one_of_the_listed_errors():
    with pytest.raises(ConfigError) as e:
        PlantConfig.from_dict({"belt_stiffness_Nm_per_rad": 1e8})
    assert len(e.value.errors) == 1 and "1000 internal steps" in e.value.errors[0]


def test_saved_toml_is_written_by_tomli_w_and_reads_back_equal(tmp_path):
    import tomllib
    c = PlantConfig(air_drag=True, encoder_counts_per_rev=2**17, encoder_noise_seed=2**40)
    path = tmp_path / "p.toml"
    c.save(path)
    d = tomllib.loads(path.read_text())["plant"]
    assert d["air_drag"] is True and d["encoder_counts_per_rev"] == 2**17
    assert isinstance(d["internal_step_s"], float) and d["internal_step_s"] == 0.0
    assert PlantConfig.load(path) == c
    assert math.isclose(d["link1_inertia_com_kgm2"], c.link1_inertia_com_kgm2, rel_tol=0)


def test_pair_checks_are_reported_with_the_field_errors_where_their_values_are_valid():
    """A bad length, a COM beyond its (valid) link, a zero drag coefficient with drag on, a floor
    above the mark and a step that does not divide the sample: five errors in one ConfigError;
    the pair with the bad length (link1_com_m against link1_length_m) is not judged."""
    with pytest.raises(ConfigError) as e:
        PlantConfig.from_dict(dict(link1_length_m=-1.0, link2_com_m=0.5, air_drag=True,
                                   drag_coefficient=0.0, floor_y_m=2.0, internal_step_s=0.0007))
    errs = e.value.errors
    assert len(errs) == 5
    for key in ("link1_length_m", "link2_com_m", "drag_coefficient", "floor_y_m",
                "internal_step_s"):
        assert sum(key in x.split(" = ")[0] for x in errs) == 1, key
