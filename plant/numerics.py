"""The plant's numerics: the internal RK4 step and the friction regularisation band.

Both are numerical choices a user should not have to make, so by default (value 0.0 in
PlantConfig) the plant chooses them from the physics:

1. the internal step h is the largest divisor Ts / n of the sample period that resolves the
   fastest mode (f_belt * h <= MAX_MODE_FREQ_TIMES_STEP) and keeps the stiff real modes of the
   dampers (belt damping, friction) inside RK4's stability region with a margin;
2. the regularisation band v_reg of the Coulomb friction is the smallest band whose slope F / v_reg
   RK4 resolves at that step, never below the physical floor V_REG_FLOOR; if the band would have
   to exceed V_REG_CAP (the friction would be visibly softened), a smaller step is taken instead.

An explicit value of either is honoured and checked against the same criteria. What can be
simulated with no more than MAX_STEPS_PER_SAMPLE internal steps per sample is accepted; the rest is
refused naming the parameter that demands the step. A given internal step is at least
sample_period_s / MAX_STEPS_PER_SAMPLE for the same reason (the time of a throw stays bounded).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

#: f_max * h_int <= this, i.e. at least 20 RK4 steps per period of the fastest mode. At
#: omega h = 2 pi 0.05 = 0.31 RK4's amplitude error per step is (omega h)^6 / 144 ~ 7e-6
#: (1.4e-4 per period, far below the belt's physical damping), its phase error per period < 1e-4.
MAX_MODE_FREQ_TIMES_STEP = 0.05

#: A damper c on a coordinate (and the regularised Coulomb friction near zero speed, whose slope
#: F / v_reg acts like one) gives a real eigenvalue -c (M^-1)_ii that the explicit integrator must
#: resolve: c h (M^-1)_ii <= this (RK4's real-axis stability limit is 2.78: a factor 5 margin).
MAX_DAMPER_RATE_TIMES_STEP = 0.5

#: The automatic band is never narrower than this (rad/s): below it the friction's sign change is
#: sharper than any real bearing's (lubricant film, elasticity of the seals).
V_REG_FLOOR = 0.025

#: The automatic band is never wider than this (rad/s, 4 x the floor): a wider band would soften
#: the Coulomb friction over a visible part of the motion, so a smaller step is taken instead.
V_REG_CAP = 0.1

#: More internal steps per sample than this are refused (the time of one throw stays bounded).
MAX_STEPS_PER_SAMPLE = 1000

#: The softest belt accepted (N m/rad): a softer one cannot hold link 2 against gravity within a
#: radian of twist, and motor 2 spins up unopposed (plant/config.py PLANT_RANGES).
MIN_BELT_STIFFNESS = 1.0

_TWIST = np.array([0.0, -1.0, 1.0])  # belt twist phi_m2 - theta2 in the tree's coordinates


@dataclass(frozen=True)
class Numerics:
    """What the plant integrates with, and why (ArmPlant.numerics)."""
    internal_step_s: float
    """Fixed RK4 step, sample_period_s / steps_per_sample."""
    steps_per_sample: int
    friction_regularisation_rad_per_s: float
    """Band v_reg of the regularised Coulomb friction."""
    belt_mode_hz: float
    """Fastest mode of the arm (the belt's), maximised over the elbow angle."""
    step_automatic: bool
    regularisation_automatic: bool
    reason: str
    """Why this step and this band (which criterion decided)."""

    def describe(self) -> str:
        """One line: the step, the band and the reason."""
        return (f"internal step {1e3 * self.internal_step_s:.4g} ms ({self.steps_per_sample} per "
                f"sample, {'automatic' if self.step_automatic else 'given'}), friction band "
                f"{self.friction_regularisation_rad_per_s:.4g} rad/s "
                f"({'automatic' if self.regularisation_automatic else 'given'}), belt mode "
                f"{self.belt_mode_hz:.1f} Hz: {self.reason}")


class NumericsError(ValueError):
    """No internal step within the bounds can simulate this configuration."""


def _elbow_grid():
    return np.linspace(0.0, math.pi, 13)


def flexible_mass_matrix(config, elbow_angle: float, held: bool = True) -> np.ndarray:
    """3x3 mass matrix in the absolute coordinates (theta1, theta2, phi_m2), kg m^2."""
    from .rigid import rigid_parameters
    p = rigid_parameters(config, held)
    c = math.cos(elbow_angle)
    return np.array([[p["M11"], p["M12"] * c, 0.0],
                     [p["M12"] * c, p["M22"] - config.rotor2_inertia_kgm2, 0.0],
                     [0.0, 0.0, config.rotor2_inertia_kgm2]])


def belt_mode_hz(config) -> float:
    """Highest undamped natural frequency (Hz) of the arm linearised about rest, with the belt as
    the only spring (gravity and friction neglected), maximised over the elbow angle."""
    k = config.belt_stiffness_Nm_per_rad
    K = k * np.array([[0.0, 0.0, 0.0], [0.0, 1.0, -1.0], [0.0, -1.0, 1.0]])
    f = 0.0
    for a in _elbow_grid():
        M = flexible_mass_matrix(config, a)
        w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
        f = max(f, math.sqrt(max(w2.max(), 0.0)) / (2 * math.pi))
    return f


def inverse_mass_rates(config) -> tuple[float, float, float]:
    """Largest (M^-1)_ii over the elbow angle in the tree's relative coordinates, 1/(kg m^2), for
    the shoulder (theta1), the elbow bearing (theta2 - theta1) and the belt twist."""
    T = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 1.0]])  # abs = T @ rel
    worst = np.zeros(3)
    for a in _elbow_grid():
        Minv = np.linalg.inv(T.T @ flexible_mass_matrix(config, a) @ T)
        worst = np.maximum(worst, [Minv[0, 0], Minv[1, 1], _TWIST @ Minv @ _TWIST])
    return float(worst[0]), float(worst[1]), float(worst[2])


@dataclass(frozen=True)
class _Physics:
    """What the criteria need from a PlantConfig, computed once."""
    f_belt: float
    minv: tuple
    friction: tuple   # ((coulomb name, F, viscous name, D, (M^-1)_ii), ...) shoulder, elbow
    belt_damping: float


def _physics(c) -> _Physics:
    minv = inverse_mass_rates(c)
    friction = (("shoulder_coulomb_Nm", c.shoulder_coulomb_Nm, "shoulder_viscous_Nms_per_rad",
                 c.shoulder_viscous_Nms_per_rad, minv[0]),
                ("elbow_coulomb_Nm", c.elbow_coulomb_Nm, "elbow_viscous_Nms_per_rad",
                 c.elbow_viscous_Nms_per_rad, minv[1]))
    return _Physics(belt_mode_hz(c), minv, friction, c.belt_damping_Nms_per_rad)


def _band_needed(F: float, D: float, minv: float, h: float) -> float:
    """Smallest v_reg with (F / v_reg + D) h minv <= MAX_DAMPER_RATE_TIMES_STEP (inf: none)."""
    room = MAX_DAMPER_RATE_TIMES_STEP / (h * minv) - D
    if F == 0.0:
        return 0.0 if room >= 0.0 else math.inf
    return F / room if room > 0.0 else math.inf


def _step_problem(ph: _Physics, h: float):
    """(parameter, value, what it needs) for the first step-only criterion h fails, else None."""
    if ph.f_belt * h > MAX_MODE_FREQ_TIMES_STEP:
        return ("belt_stiffness_Nm_per_rad", None,
                f"its belt mode of {ph.f_belt:.1f} Hz needs f_belt * internal_step_s <= "
                f"{MAX_MODE_FREQ_TIMES_STEP}, i.e. internal_step_s <= "
                f"{MAX_MODE_FREQ_TIMES_STEP / ph.f_belt:.3g} s")
    if ph.belt_damping * h * ph.minv[2] > MAX_DAMPER_RATE_TIMES_STEP:
        return ("belt_damping_Nms_per_rad", None,
                f"it needs d h (M^-1)_twist <= {MAX_DAMPER_RATE_TIMES_STEP}, i.e. internal_step_s "
                f"<= {MAX_DAMPER_RATE_TIMES_STEP / (ph.belt_damping * ph.minv[2]):.3g} s")
    for _, _, nd, D, minv in ph.friction:
        if D * h * minv > MAX_DAMPER_RATE_TIMES_STEP:
            return (nd, None, f"it needs D h (M^-1)_ii <= {MAX_DAMPER_RATE_TIMES_STEP}, i.e. "
                              f"internal_step_s <= {MAX_DAMPER_RATE_TIMES_STEP / (D * minv):.3g} s")
    return None


def _band_for(ph: _Physics, h: float, v_given: float):
    """(band, deciding joint name or None, problem or None) at step h; v_given 0 = automatic."""
    needs = [(_band_needed(F, D, minv, h), nf, F) for nf, F, _, D, minv in ph.friction]
    need, name, F = max(needs)
    if v_given > 0.0:
        if need > v_given:
            return v_given, name, (
                "friction_regularisation_rad_per_s", v_given,
                f"{name} = {F!r} N m needs a band >= {need:.3g} rad/s at internal_step_s = "
                f"{h:.6g} s (criterion (F/v_reg + D) h (M^-1)_ii <= "
                f"{MAX_DAMPER_RATE_TIMES_STEP})")
        return v_given, None, None
    if need <= V_REG_FLOOR:
        return V_REG_FLOOR, None, None
    if need <= V_REG_CAP:
        return need, name, None
    return need, name, (name, F, f"at internal_step_s = {h:.6g} s it needs a friction band of "
                                 f"{need:.3g} rad/s > {V_REG_CAP} rad/s")


def _allowed(ph: _Physics, c, name: str, h: float) -> str:
    """The range of parameter `name` that the criteria accept at step h."""
    if name == "belt_stiffness_Nm_per_rad":
        kmax = c.belt_stiffness_Nm_per_rad * (MAX_MODE_FREQ_TIMES_STEP / (h * ph.f_belt)) ** 2
        return f"[{MIN_BELT_STIFFNESS:g}, {kmax:.4g}] N m/rad with these inertias"
    if name == "belt_damping_Nms_per_rad":
        return f"[0, {MAX_DAMPER_RATE_TIMES_STEP / (h * ph.minv[2]):.4g}] N m s/rad"
    for nf, F, nd, D, minv in ph.friction:
        room = MAX_DAMPER_RATE_TIMES_STEP / (h * minv)
        if name == nd:
            return f"[0, {room:.4g}] N m s/rad"
        if name == nf:
            return f"[0, {max(V_REG_CAP * (room - D), 0.0):.4g}] N m with {nd} = {D!r}"
    if name == "friction_regularisation_rad_per_s":
        need = max(_band_needed(F, D, minv, h) for _, F, _, D, minv in ph.friction)
        return f"0 (automatic) or >= {need:.4g} rad/s"
    return "a value the criteria accept"


def _reason(c, ph, h, n, v, band_name, why_smaller) -> str:
    if c.internal_step_s > 0.0:
        step = f"step given (f_belt h = {ph.f_belt * h:.3g} <= {MAX_MODE_FREQ_TIMES_STEP})"
    elif why_smaller is None:
        step = (f"h = Ts/{n}, the largest divisor of Ts = {c.sample_period_s:g} s with "
                f"f_belt h = {ph.f_belt * h:.3g} <= {MAX_MODE_FREQ_TIMES_STEP}")
    else:
        name, value, why = why_smaller
        step = f"h = Ts/{n}, since at Ts/{n - 1} {name} = {value!r}: {why}"
    if c.friction_regularisation_rad_per_s > 0.0:
        band = f"band {v:.4g} rad/s given"
    elif band_name is None:
        band = f"band {v:.4g} rad/s, the floor"
    else:
        band = f"band {v:.4g} rad/s needed by {band_name} at this step"
    return f"{step}; {band}"


def choose_numerics(config) -> Numerics:
    """The internal step and the friction band for a PlantConfig whose physical values are valid
    (PlantConfig.validate checks them first). Raises NumericsError naming the parameter that
    demands more than MAX_STEPS_PER_SAMPLE steps per sample, or an explicit value that fails.
    Remembered per configuration (its field values), since a config is often validated several
    times before it is built (the disturbance's apply, then the plant)."""
    key = field_values(config)
    found = _CHOSEN.get(key)
    if found is None:
        if len(_CHOSEN) >= 512:
            _CHOSEN.clear()
        found = _CHOSEN[key] = _choose(config)
    return found


_CHOSEN: dict = {}   # field values of a PlantConfig -> its Numerics


def field_values(config) -> tuple:
    """The values of a dataclass's fields, in order (dataclasses.astuple without its deep copy:
    the fields of a PlantConfig are numbers and booleans)."""
    names = _FIELD_NAMES.get(type(config))
    if names is None:
        names = _FIELD_NAMES[type(config)] = tuple(f.name for f in dataclasses.fields(config))
    return tuple([getattr(config, n) for n in names])


_FIELD_NAMES: dict = {}


def _choose(config) -> Numerics:
    c = config
    ph = _physics(c)
    Ts = c.sample_period_s
    v_given = c.friction_regularisation_rad_per_s
    step_given = c.internal_step_s > 0.0
    # the belt mode alone needs n >= f_belt Ts / MAX_MODE_FREQ_TIMES_STEP: start there
    n_min = max(1, math.ceil(ph.f_belt * Ts / MAX_MODE_FREQ_TIMES_STEP - 1e-9))
    if step_given:
        n_given = round(Ts / c.internal_step_s)
        if n_given > MAX_STEPS_PER_SAMPLE:
            raise NumericsError(f"PlantConfig.internal_step_s = {c.internal_step_s!r} is out of range: it "
                                f"gives {n_given} internal steps per sample of {Ts:g} s (a throw's time "
                                f"grows with them); allowed: 0 (automatic) or a divisor of sample_period_s "
                                f"in [{Ts / MAX_STEPS_PER_SAMPLE:.6g}, {Ts:g}] s (at most "
                                f"{MAX_STEPS_PER_SAMPLE} steps per sample)")
        candidates = [n_given]
    else:
        candidates = range(n_min, MAX_STEPS_PER_SAMPLE + 1)
    h = c.internal_step_s if step_given else Ts / MAX_STEPS_PER_SAMPLE
    problem = None if candidates else _step_problem(ph, h)
    for n in candidates:
        h = c.internal_step_s if step_given else Ts / n
        last, problem = problem, _step_problem(ph, h)
        if problem is None:
            v, band_name, problem = _band_for(ph, h, v_given)
        if problem is None:
            why_smaller = None
            if last is not None and last[0] != "belt_stiffness_Nm_per_rad":
                why_smaller = (last[0], getattr(c, last[0]) if last[1] is None else last[1], last[2])
            return Numerics(h, n, v, ph.f_belt, not step_given, v_given == 0.0,
                            _reason(c, ph, h, n, v, band_name, why_smaller))
    name, value, why = problem
    value = getattr(c, name) if value is None else value
    if step_given:
        raise NumericsError(f"PlantConfig.{name} = {value!r} cannot be simulated at the given "
                            f"internal_step_s = {c.internal_step_s!r}: {why}; allowed: "
                            f"{_allowed(ph, c, name, h)} at this step, or internal_step_s = 0 "
                            f"(automatic)")
    raise NumericsError(f"PlantConfig.{name} = {value!r} demands more than "
                        f"{MAX_STEPS_PER_SAMPLE} internal steps per sample of {Ts:g} s: {why}; "
                        f"allowed: {_allowed(ph, c, name, h)}")
