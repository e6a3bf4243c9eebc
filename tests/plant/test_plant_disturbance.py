"""The trial-to-trial disturbance model: seeded, of the documented size, off = deterministic."""

import numpy as np
import pytest

from plant import ArmPlant, Disturbance, PlantConfig
from plant_helpers import pd_throw


def test_off_leaves_the_config_unchanged_and_the_throw_identical():
    base = PlantConfig()
    cfg = Disturbance(enabled=False).sample(np.random.default_rng(3)).apply(base)
    assert cfg == base
    assert pd_throw(ArmPlant(cfg))[0] == pd_throw(ArmPlant(base))[0]


def test_same_seed_same_realisations_other_seed_other():
    d = Disturbance()
    a = d.configs(PlantConfig(), 10, seed=5)
    b = d.configs(PlantConfig(), 10, seed=5)
    c = d.configs(PlantConfig(), 10, seed=6)
    assert a == b and a != c


def test_realisations_have_the_documented_spread():
    """2000 draws: friction factors uniform in [0.8, 1.2] (mean 1, sd 0.4/sqrt(12) = 0.115),
    payload sd 5 % (0.5 g), latency mean 2 ms sd 0.5 ms, clipped to [0, 3.5 ms]. Sample
    statistics of n = 2000 are within 3 sd of the mean: sd/sqrt(n) ~ 2.2 % of the sd."""
    d = Disturbance()
    rng = np.random.default_rng(11)
    r = [d.sample(rng) for _ in range(2000)]
    f = np.array([x.shoulder_coulomb_factor for x in r])
    assert f.min() >= 0.8 and f.max() <= 1.2
    assert f.std() == pytest.approx(0.4 / np.sqrt(12), rel=0.05)
    m = np.array([x.object_mass_factor for x in r])
    assert m.std() == pytest.approx(0.05, rel=0.07)
    lat = np.array([x.release_latency_s for x in r])
    assert lat.mean() == pytest.approx(0.002, abs=3 * 0.0005 / np.sqrt(2000))
    assert lat.std() == pytest.approx(0.0005, rel=0.07)
    assert lat.min() >= 0.0 and lat.max() <= 0.0035 + 1e-15
    assert all(x.encoder_counts_per_rev == 2**17 for x in r)


def test_disturbed_throws_scatter_by_a_plausible_amount():
    """Ten disturbed demo throws: mostly the release latency (2 +- 0.5 ms) moves the hit, by
    roughly 9 mm per ms of release timing at the mark (the hand moves at ~5.4 m/s), so a
    scatter of a few mm to ~2 cm is expected; all must still hit and the scatter must lie in
    [1 mm, 5 cm]."""
    cfgs = Disturbance().configs(PlantConfig(), 10, seed=2)
    y = []
    for c in cfgs:
        r, _ = pd_throw(ArmPlant(c))
        assert r.status == "hit"
        y.append(r.y_hit)
    assert 1e-3 < np.std(y) < 0.05


def test_bad_disturbance_parameters_are_refused():
    with pytest.raises(ValueError, match="friction_spread_rel"):
        Disturbance(friction_spread_rel=1.5)
    with pytest.raises(ValueError, match="latency_sd_s"):
        Disturbance(latency_sd_s=-1.0)
