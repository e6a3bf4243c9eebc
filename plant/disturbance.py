"""Trial-to-trial variation of the plant: explicit, seeded, of physically plausible size.

Nothing here is tuned to the paper's results; the sizes are what a small direct-drive arm with a
spring-and-solenoid hand shows from throw to throw:

- friction: each of D1, F1, D2, F2 scaled by an independent factor uniform in
  [1 - friction_spread_rel, 1 + friction_spread_rel] (default +-20 %: bearing friction changes
  with temperature and lubricant distribution between throws);
- payload: object mass normal with relative sd `payload_mass_sd_rel` (default 5 %, i.e. 0.5 g
  on 10 g), clipped to +-3 sd (objects of one batch differ in mass);
- release latency: solenoid opening delay normal with mean `latency_mean_s` (2 ms) and sd
  `latency_sd_s` (0.5 ms), clipped to [0, mean + 3 sd];
- encoders: resolution `encoder_counts_per_rev` (default 2^17 = 131072 counts/rev, 48 urad, a
  typical DD-motor resolver) and Gaussian noise `encoder_noise_rad` (default 10 urad), with a new
  noise seed per throw.

Two mechanisms are off by default (every result with the defaults is as before them):

- release kick: the spring gripper adds a velocity to the object as it opens, each world-frame
  component normal with sd `release_kick_sd_m_per_s`, clipped to +-3 sd (the fingers do not open
  the same way twice: the object slides on them, the solenoid's stroke varies);
- friction warm-up: D1, F1, D2, F2 of throw i are further multiplied by
  (1 + friction_drift_per_throw_rel)^i (bearings and grease warming up over a session; negative
  is a friction that falls). This needs the throw's index: `sample(rng, throw=i)`.

Usage: `real = Disturbance().sample(rng)` with a numpy Generator, then `real.apply(config)` gives
that throw's PlantConfig. `Disturbance(enabled=False)` leaves the configuration unchanged, so
everything is deterministic with the disturbance off.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .checks import ConfigError, Range, check_fields, split_known
from .config import PlantConfig

#: Allowed values of every Disturbance field.
DISTURBANCE_RANGES = {
    "friction_spread_rel": Range(0.0, 0.9), "payload_mass_sd_rel": Range(0.0, 0.3),
    "latency_mean_s": Range(0.0, 0.1, "s"), "latency_sd_s": Range(0.0, 0.05, "s"),
    "encoder_counts_per_rev": Range(0, 2**48, "(0 = ideal)"),
    "encoder_noise_rad": Range(0.0, 0.01, "rad"),
    "release_kick_sd_m_per_s": Range(0.0, 2.0, "m/s"),
    "friction_drift_per_throw_rel": Range(-0.1, 0.1, "per throw"),
}


@dataclass(frozen=True)
class DisturbanceRealisation:
    """One throw's draw. Factors multiply the base configuration; None leaves a value as it is."""
    shoulder_viscous_factor: float = 1.0
    shoulder_coulomb_factor: float = 1.0
    elbow_viscous_factor: float = 1.0
    elbow_coulomb_factor: float = 1.0
    object_mass_factor: float = 1.0
    release_latency_s: Optional[float] = None
    encoder_counts_per_rev: Optional[int] = None
    encoder_noise_rad: Optional[float] = None
    encoder_noise_seed: Optional[int] = None
    release_kick_x_m_per_s: Optional[float] = None
    release_kick_y_m_per_s: Optional[float] = None

    def apply(self, config: PlantConfig) -> PlantConfig:
        """A new, validated PlantConfig with this realisation applied to `config`."""
        c = config
        changes = dict(
            shoulder_viscous_Nms_per_rad=c.shoulder_viscous_Nms_per_rad * self.shoulder_viscous_factor,
            shoulder_coulomb_Nm=c.shoulder_coulomb_Nm * self.shoulder_coulomb_factor,
            elbow_viscous_Nms_per_rad=c.elbow_viscous_Nms_per_rad * self.elbow_viscous_factor,
            elbow_coulomb_Nm=c.elbow_coulomb_Nm * self.elbow_coulomb_factor,
            object_mass_kg=c.object_mass_kg * self.object_mass_factor,
        )
        for name in ("release_latency_s", "encoder_counts_per_rev", "encoder_noise_rad",
                     "encoder_noise_seed", "release_kick_x_m_per_s", "release_kick_y_m_per_s"):
            v = getattr(self, name)
            if v is not None:
                changes[name] = v
        return dataclasses.replace(c, **changes).validate()


@dataclass(frozen=True)
class Disturbance:
    """The disturbance model's parameters (see the module docstring for the reasoning)."""
    enabled: bool = True
    friction_spread_rel: float = 0.20
    payload_mass_sd_rel: float = 0.05
    latency_mean_s: float = 0.002
    latency_sd_s: float = 0.0005
    encoder_counts_per_rev: int = 2**17
    encoder_noise_rad: float = 1.0e-5
    release_kick_sd_m_per_s: float = 0.0
    friction_drift_per_throw_rel: float = 0.0

    def __post_init__(self):
        errors = check_fields(self, "Disturbance", DISTURBANCE_RANGES)
        if errors:
            raise ConfigError(errors)

    @classmethod
    def from_dict(cls, d: dict) -> "Disturbance":
        """A Disturbance from a table of field values (missing ones keep the defaults);
        ConfigError lists every unknown name and every invalid value at once."""
        known, errors = split_known(cls, "Disturbance", d)
        try:
            result = cls(**known)
        except ConfigError as exc:
            errors += exc.errors
        if errors:
            raise ConfigError(errors)
        return result

    def sample(self, rng: np.random.Generator, throw: Optional[int] = None) -> DisturbanceRealisation:
        """One throw's realisation, drawn from rng in a fixed order (reproducible per seed).
        `throw`: the throw's index in its series (0, 1, ...), needed only by the friction drift
        (ValueError without it when friction_drift_per_throw_rel is not 0). The release kick is
        drawn after everything else and only when its sd is not 0, so the other draws are the
        same with and without it."""
        if not self.enabled:
            return DisturbanceRealisation()
        d = self.friction_drift_per_throw_rel
        if d != 0.0 and (isinstance(throw, bool) or not isinstance(throw, int) or throw < 0):
            raise ValueError(f"Disturbance.sample: throw = {throw!r} is invalid; allowed: the throw's "
                             f"index, an integer >= 0 (friction_drift_per_throw_rel = {d!r} needs it)")
        s = self.friction_spread_rel
        f = rng.uniform(1.0 - s, 1.0 + s, size=4)
        if d != 0.0:
            f = f * (1.0 + d) ** throw
        m = 1.0 + self.payload_mass_sd_rel * float(np.clip(rng.standard_normal(), -3.0, 3.0))
        lat = self.latency_mean_s + self.latency_sd_s * float(rng.standard_normal())
        lat = float(np.clip(lat, 0.0, self.latency_mean_s + 3.0 * self.latency_sd_s))
        seed = int(rng.integers(0, 2**31 - 1))
        kick = {}
        if self.release_kick_sd_m_per_s > 0.0:
            kx, ky = np.clip(rng.standard_normal(2), -3.0, 3.0) * self.release_kick_sd_m_per_s
            kick = dict(release_kick_x_m_per_s=float(kx), release_kick_y_m_per_s=float(ky))
        return DisturbanceRealisation(
            shoulder_viscous_factor=float(f[0]), shoulder_coulomb_factor=float(f[1]),
            elbow_viscous_factor=float(f[2]), elbow_coulomb_factor=float(f[3]),
            object_mass_factor=m, release_latency_s=lat,
            encoder_counts_per_rev=self.encoder_counts_per_rev,
            encoder_noise_rad=self.encoder_noise_rad, encoder_noise_seed=seed, **kick)

    def configs(self, base: PlantConfig, n: int, seed: int) -> list[PlantConfig]:
        """Configurations for n throws from one seed (the experiment's 10 throws)."""
        rng = np.random.default_rng(seed)
        return [self.sample(rng, throw=i).apply(base) for i in range(n)]
