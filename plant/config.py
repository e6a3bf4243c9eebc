"""Physical parameters of the throwing arm, their validation, file I/O and the rigid map (Eq. 1).

Everything is SI; the unit is in each field name. The defaults describe the paper's robot as far as
the paper fixes it (two 0.304 m links of about 1 kg, a 10 g object, 6 ms sampling) and plausible
values where it does not (DD-motor rotor inertias, belt stiffness, friction); the reasons are in the
field docstrings below and in plant/README.md.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path


from .checks import ConfigError, Range, check_fields, split_known
from .numerics import (MAX_DAMPER_RATE_TIMES_STEP, MAX_MODE_FREQ_TIMES_STEP, MIN_BELT_STIFFNESS,  # noqa: F401
                       Numerics, NumericsError, belt_mode_hz, choose_numerics, field_values, flexible_mass_matrix)

_VALID: dict = {}   # (field types, field values) of the PlantConfigs found valid


@dataclass
class PlantConfig:
    """Parameters of the arm, the belt, the friction, the object, the target plane and the sensors.

    Geometry and masses (link 1 from the shoulder, link 2 from the elbow; theta absolute from +x):
    link 2's 1 kg is split into the bar (`link2_mass_kg`, COM `link2_com_m` from the elbow) and
    the hand (`hand_mass_kg`, a point mass at the tip; the hand keeps a fixed orientation, so as a
    point mass it has no rotational inertia of its own). The object, while held, is a further point
    mass at the hand.
    """

    # --- links -------------------------------------------------------------------------------
    link1_length_m: float = 0.304
    """Shoulder to elbow (paper: 0.304 m)."""
    link2_length_m: float = 0.304
    """Elbow to hand (paper: 0.304 m)."""
    link1_mass_kg: float = 1.0
    """Link 1 incl. the elbow bearing (paper: 'about 1 kg')."""
    link1_com_m: float = 0.152
    """Distance shoulder -> COM of link 1 (mid-link)."""
    link1_inertia_com_kgm2: float = 1.0 * 0.304**2 / 12.0
    """Inertia of link 1 about its COM, z axis (uniform bar: m l^2 / 12)."""
    link2_mass_kg: float = 0.85
    """Link 2 bar without the hand (bar + hand = 1 kg, the paper's 'about 1 kg')."""
    link2_com_m: float = 0.152
    """Distance elbow -> COM of the bar of link 2 (mid-link)."""
    link2_inertia_com_kgm2: float = 0.85 * 0.304**2 / 12.0
    """Inertia of the bar of link 2 about its COM, z axis (uniform bar)."""
    hand_mass_kg: float = 0.15
    """Hand with its solenoid gripper, a point mass at the tip of link 2."""

    # --- drives ------------------------------------------------------------------------------
    rotor1_inertia_kgm2: float = 0.01
    """Rotor of DD motor 1, turns with theta1 (added to link 1)."""
    rotor2_inertia_kgm2: float = 0.01
    """Rotor of DD motor 2 at the base, turns with the motor-2 angle phi_m2."""
    belt_stiffness_Nm_per_rad: float = 400.0
    """Torsional stiffness of the timing belt (ratio 1) between phi_m2 and theta2. With link 1
    held, rotor 2 (0.01) against link 2 + hand + object about the elbow (0.041 kg m^2) gives
    f = sqrt(k (1/J_r2 + 1/J_L2)) / 2 pi = 35.5 Hz; see belt_mode_hz() for the full arm."""
    belt_damping_Nms_per_rad: float = 0.1
    """Belt damping on the twist rate: zeta = d / (2 sqrt(k J_eff)) = 2.8 % for the defaults."""
    shoulder_viscous_Nms_per_rad: float = 0.05
    """Viscous friction on theta1' (paper's D1)."""
    shoulder_coulomb_Nm: float = 0.1
    """Coulomb friction on theta1' (paper's F1), regularised, see friction_regularisation_rad_per_s."""
    elbow_viscous_Nms_per_rad: float = 0.05
    """Viscous friction in the elbow bearing on theta2' - theta1' (paper's D2)."""
    elbow_coulomb_Nm: float = 0.1
    """Coulomb friction in the elbow bearing on theta2' - theta1' (paper's F2)."""
    friction_regularisation_rad_per_s: float = 0.0
    """Coulomb friction is F * v / v_reg for |v| <= v_reg and F sgn(v) beyond (Exudyn's
    CoordinateSpringDamperExt with frictionProportionalZone = v_reg). 0 = automatic: the narrowest
    band RK4 resolves at the internal step, at least 0.025 rad/s (plant/numerics.py)."""

    # --- environment, object, target -----------------------------------------------------------
    gravity_m_per_s2: float = 9.81
    """Gravity along -y."""
    object_mass_kg: float = 0.01
    """Thrown object (paper: 0.01 kg); part of the hand's mass while held."""
    release_latency_s: float = 0.0
    """Mechanical latency from the release command (at a sample) to the object leaving the hand."""
    release_kick_x_m_per_s: float = 0.0
    """Velocity the spring gripper adds to the object as it leaves the hand, x component (world
    frame: the hand keeps its orientation). The object's velocity at release is the hand's plus
    this; the reaction on the arm (object mass times the kick) is neglected. 0 = none."""
    release_kick_y_m_per_s: float = 0.0
    """The same, y component."""
    air_drag: bool = False
    """Quadratic air drag on the object in flight (off, as in the paper's Eq. 16)."""
    drag_coefficient: float = 0.47
    """Drag coefficient C_d (a sphere at Re ~ 1e4)."""
    object_diameter_m: float = 0.03
    """Diameter of the object for the drag's frontal area."""
    air_density_kg_per_m3: float = 1.2
    """Air density."""
    target_x_m: float = -2.0
    """x of the vertical target plane (the mark p_e, paper: -2.0 m)."""
    target_y_m: float = 0.5
    """y of the mark (paper: 0.5 m); target error e = target_y_m - y_hit."""
    floor_y_m: float = -1.0
    """An object below this height before reaching the plane has 'landed' (the floor under the
    robot's table)."""
    flight_time_max_s: float = 3.0
    """A flight still pending this long after release is reported as 'timeout'."""

    # --- integration ---------------------------------------------------------------------------
    internal_step_s: float = 0.0
    """Fixed step of the explicit RK4 integrator, a divisor of sample_period_s. 0 = automatic: the
    largest divisor that resolves the belt mode and the dampers (plant/numerics.py)."""
    sample_period_s: float = 0.006
    """The master's chunk (paper: Ts = 6 ms); step(h) accepts any multiple of internal_step_s."""

    # --- sensors -------------------------------------------------------------------------------
    encoder_counts_per_rev: int = 0
    """Encoder resolution of both motors; 0 = ideal (no quantisation)."""
    encoder_noise_rad: float = 0.0
    """Standard deviation of Gaussian noise added to each encoder reading; 0 = none."""
    encoder_noise_seed: int = 0
    """Seed of the encoder-noise generator (reseeded at every reset, so runs repeat)."""
    encoder_rate_window_s: float = 0.0005
    """The drive reports as rate the difference of its last two readings, taken this far apart,
    divided by it (its own sampling period; independent of the integrator's step)."""

    # ------------------------------------------------------------------------------------------
    def problems(self) -> list[str]:
        """Every problem of this configuration (empty if valid): wrong kinds, values outside
        PLANT_RANGES, inconsistent pairs (checked where both values are valid on their own) and,
        if all that is fine, what the numerics refuse."""
        errors = check_fields(self, "PlantConfig", PLANT_RANGES)
        bad = {e.split(" = ", 1)[0].removeprefix("PlantConfig.") for e in errors}

        def pair(names, ok, message):
            """Append message unless ok() holds; not evaluated if a value involved is bad."""
            if not bad.intersection(names) and not ok():
                errors.append(message)

        for com, length in (("link1_com_m", "link1_length_m"), ("link2_com_m", "link2_length_m")):
            pair((com, length), lambda: getattr(self, com) <= getattr(self, length),
                 f"PlantConfig.{com} = {getattr(self, com)!r} is out of range; "
                 f"allowed: [0, {length} = {getattr(self, length)!r}] m")
        for n in ("drag_coefficient", "object_diameter_m", "air_density_kg_per_m3"):
            pair((n, "air_drag"), lambda: self.air_drag is not True or getattr(self, n) > 0,
                 f"PlantConfig.{n} = {getattr(self, n)!r} is out of range; "
                 f"allowed: > 0 when air_drag is on")
        pair(("floor_y_m", "target_y_m"), lambda: self.floor_y_m < self.target_y_m,
             f"PlantConfig.floor_y_m = {self.floor_y_m!r} is out of range; allowed: "
             f"< target_y_m = {self.target_y_m!r} m")
        if not bad.intersection(("internal_step_s", "sample_period_s")) and self.internal_step_s > 0:
            ratio = self.sample_period_s / self.internal_step_s
            pair((), lambda: abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)
                 and round(ratio) >= 1,
                 f"PlantConfig.internal_step_s = {self.internal_step_s!r} is invalid; allowed: 0 "
                 f"(automatic) or a divisor of sample_period_s = {self.sample_period_s} s "
                 f"(ratio is {ratio:.6g})")
        if not errors:
            try:
                choose_numerics(self)
            except NumericsError as exc:
                errors.append(str(exc))
        return errors

    def validate(self) -> "PlantConfig":
        """Raise ConfigError (a ValueError) listing every problem; return self if there is none.
        Field values (with their types) once found valid are remembered, since a configuration
        is validated several times on its way to the plant (the disturbance's apply, then the
        plant) and a campaign builds one per throw."""
        values = field_values(self)
        try:
            key = (tuple(map(type, values)), values)
            if key in _VALID:
                return self
        except TypeError:       # an unhashable value: not a valid one either
            key = None
        errors = self.problems()
        if errors:
            raise ConfigError(errors)
        if key is not None:
            if len(_VALID) >= 4096:
                _VALID.clear()
            _VALID[key] = True
        return self

    # --- files ---------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PlantConfig":
        """A validated PlantConfig from a table of field values (missing ones keep the defaults);
        ConfigError lists every unknown name and every invalid value at once."""
        known, errors = split_known(cls, "PlantConfig", d)
        config = cls(**known)
        errors += config.problems()
        if errors:
            raise ConfigError(errors)
        return config

    def save(self, path: str | Path) -> None:
        """Write TOML (suffix .toml, a [plant] table) or JSON (any other suffix)."""
        path = Path(path)
        d = self.to_dict()
        if path.suffix == ".toml":
            import tomli_w  # only here: the plant itself (and its FMU) needs numpy and exudyn only
            text = ("# PlantConfig (plant/config.py); SI units as in the names\n"
                    + tomli_w.dumps({"plant": d}))
        else:
            text = json.dumps(d, indent=2) + "\n"
        path.write_text(text)

    @classmethod
    def load(cls, path: str | Path) -> "PlantConfig":
        """Read TOML (a [plant] table or top-level keys) or JSON; missing keys keep the defaults."""
        path = Path(path)
        if path.suffix == ".toml":
            d = tomllib.loads(path.read_text())
            d = d.get("plant", d)
        else:
            d = json.loads(path.read_text())
        return cls.from_dict(d)


def field_docs() -> dict:
    """The docstring under each PlantConfig field (read from this file's source), by name."""
    import ast
    tree = ast.parse(Path(__file__).read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "PlantConfig")
    docs, body = {}, cls.body
    for a, b in zip(body, body[1:]):
        if (isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)):
            docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def _r(lo, hi, unit="", lo_open=False):
    return Range(lo, hi, unit, lo_open)


#: Allowed values of every PlantConfig field. The upper bounds are far beyond any table-top arm,
#: chosen so that memory and time stay finite: the numerics refuse what would need more than 1000
#: internal steps per sample (and a given internal_step_s below sample_period_s / 1000), flights
#: end after at most 60 s. The belt is at least 1 N m/rad: a softer one cannot hold link 2 of the
#: paper's arm against gravity within a radian of twist (Mg2 / k ~ 1.7 rad at 1 N m/rad), and
#: below ~0.5 N m/rad motor 2 spins up unopposed until the state runs away in the first samples.
PLANT_RANGES = {
    "link1_length_m": _r(0, 10, "m", True), "link2_length_m": _r(0, 10, "m", True),
    "link1_mass_kg": _r(0, 1000, "kg", True), "link1_com_m": _r(0, 10, "m"),
    "link1_inertia_com_kgm2": _r(0, 1000, "kg m^2"),
    "link2_mass_kg": _r(0, 1000, "kg", True), "link2_com_m": _r(0, 10, "m"),
    "link2_inertia_com_kgm2": _r(0, 1000, "kg m^2"), "hand_mass_kg": _r(0, 1000, "kg"),
    "rotor1_inertia_kgm2": _r(0, 100, "kg m^2", True),
    "rotor2_inertia_kgm2": _r(0, 100, "kg m^2", True),
    "belt_stiffness_Nm_per_rad": _r(MIN_BELT_STIFFNESS, 1e9, "N m/rad"),
    "belt_damping_Nms_per_rad": _r(0, 1e4, "N m s/rad"),
    "shoulder_viscous_Nms_per_rad": _r(0, 1e4, "N m s/rad"),
    "shoulder_coulomb_Nm": _r(0, 1e4, "N m"),
    "elbow_viscous_Nms_per_rad": _r(0, 1e4, "N m s/rad"), "elbow_coulomb_Nm": _r(0, 1e4, "N m"),
    "friction_regularisation_rad_per_s": _r(0, 10, "rad/s (0 = automatic)"),
    "gravity_m_per_s2": _r(0, 100, "m/s^2", True), "object_mass_kg": _r(0, 100, "kg", True),
    "release_latency_s": _r(0, 1, "s"), "drag_coefficient": _r(0, 10),
    "release_kick_x_m_per_s": _r(-10, 10, "m/s"), "release_kick_y_m_per_s": _r(-10, 10, "m/s"),
    "object_diameter_m": _r(0, 10, "m"), "air_density_kg_per_m3": _r(0, 100, "kg/m^3"),
    "target_x_m": _r(-1e4, 1e4, "m"), "target_y_m": _r(-1e4, 1e4, "m"),
    "floor_y_m": _r(-1e4, 1e4, "m"), "flight_time_max_s": _r(0, 60, "s", True),
    "internal_step_s": _r(0, 1, "s (0 = automatic)"), "sample_period_s": _r(0, 1, "s", True),
    "encoder_counts_per_rev": _r(0, 2**48, "(0 = ideal)"), "encoder_noise_rad": _r(0, 1, "rad"),
    "encoder_noise_seed": _r(0, 2**63 - 1), "encoder_rate_window_s": _r(0, 0.002, "s", True),
}
