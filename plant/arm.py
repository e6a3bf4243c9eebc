"""The throwing arm in Exudyn, stepped by the master in chunks (the interface is in plant/README.md).

Model (plant/README.md, section "Model"): one ObjectKinematicTree with three revolute joints in
minimal coordinates q = [theta1, theta2 - theta1, phi_m2 - theta1]:
  link 1 (parent: base, at the shoulder), link 2 (parent: link 1, at the elbow) and the rotor of
  motor 2 (parent: link 1, on the shoulder axis), so the belt twist phi_m2 - theta2 = q[2] - q[1]
  is a plain CoordinateSpringDamper between two tree coordinates.
Motor 1's torque acts between base and link 1; motor 2's stator is on the base, so its torque acts
between base and rotor: as tree joint forces that is [tau1 + tau2, 0, tau2] (a tree joint torque
acts on the link and, reversed, on its parent). Friction: CoordinateSpringDamperExt on q[0]
(shoulder) and on q[1] (elbow bearing, so its reaction acts on link 1). The object is a
MassPoint2D that sits still (no load) while held, its mass lumped into link 2's tip; at release
its state is set to the hand's and gravity (and optionally drag) acts on it. Integration: explicit
RK4 with a fixed step, MainSolverExplicit initialised once per reset and advanced with SolveSteps.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Optional

import numpy as np
import exudyn as exu
from exudyn.itemInterface import (NodeGenericODE2, ObjectKinematicTree, NodePointGround,
                                  MarkerNodeCoordinate, CoordinateSpringDamper,
                                  CoordinateSpringDamperExt, NodePoint2D, MassPoint2D,
                                  MarkerNodePosition, LoadForceVector)

from .config import PlantConfig
from .numerics import Numerics, choose_numerics

_TWO_PI = 2.0 * math.pi

#: Runaway bounds, checked after every chunk. A joint turning more than MAX_ANGLE_PER_STEP rad
#: per internal step (208 rad/s = 2000 rpm at 1.2 ms; a throw needs ~20 rad/s) is beyond what
#: the step resolves (its Coriolis terms have rates ~ omega) and beyond any DD motor of this
#: size; MAX_RATE (m/s for the object, rad/s at most for the joints) and MAX_COORDINATE (rad, m)
#: bound the rest. A violation is a PlantError, not a result.
MAX_ANGLE_PER_STEP = 0.25
MAX_RATE = 1.0e4
MAX_COORDINATE = 1.0e5

#: step(h) advances at most this much simulated time, and at most MAX_STEPS_PER_CALL internal
#: steps, in one call, so that one call cannot block its caller for minutes.
MAX_CHUNK_S = 60.0
MAX_STEPS_PER_CALL = 100_000
#: run_samples takes at most this many internal steps in one call (about a minute of computing).
MAX_STEPS_PER_RUN = 10_000_000

#: Encoder noise is drawn this many values at a time (ArmPlant._normal).
NOISE_BLOCK = 256


class PlantError(RuntimeError):
    """The plant's state became non-finite or ran away (the torque was beyond what the arm can
    take); the message names the time, the torque and the state. reset() starts afresh."""


@dataclass(frozen=True)
class PlantState:
    """True state of the plant at time t (SI units: s, rad, rad/s, m, m/s)."""
    t: float
    theta1: float
    theta2: float
    rotor2_angle: float
    omega1: float
    omega2: float
    rotor2_rate: float
    belt_twist: float
    """rotor2_angle - theta2 (rad)."""
    hand_x: float
    hand_y: float
    hand_xdot: float
    hand_ydot: float
    object_x: float
    object_y: float
    object_xdot: float
    object_ydot: float
    released: bool
    """The object has left the hand (release command plus latency have passed)."""
    release_time: Optional[float]
    """Time the object left the hand, None while held."""
    flight_status: str
    """See FlightResult.status."""
    release_command_time: Optional[float] = None
    """Time the release was commanded (s), None until commanded."""


@dataclass(frozen=True)
class FlightResult:
    """Outcome of the throw.

    status: 'held' (no release yet, or the latency not yet over), 'pending' (in the air, no
    outcome yet), and the final ones: 'hit' (crossed x = target_x_m: y_hit, target_error, t_hit
    are set), 'landed' (went below floor_y_m before the plane), 'away' (released with no
    velocity towards the plane, so it could never reach it; reported once it is down),
    'timeout' (still in the air flight_time_max_s after release). For the final ones, end_x,
    end_y, end_t say where and when the flight ended ('hit': at the plane; 'landed', 'away': on
    the floor; 'timeout': the last position). target_error is None unless 'hit'.
    """
    status: str
    y_hit: Optional[float] = None
    target_error: Optional[float] = None
    """target_y_m - y_hit (m), the sign convention of Eq. 21 and Table 1."""
    t_hit: Optional[float] = None
    end_x: Optional[float] = None
    end_y: Optional[float] = None
    end_t: Optional[float] = None
    release_time: Optional[float] = None
    release_state: Optional[tuple] = None
    """(x, y, xdot, ydot) of the object as it left the hand."""
    release_command_time: Optional[float] = None
    """Time the release was commanded (s): the sample time plus the step's release_delay; the
    object leaves release_latency_s later. None until commanded."""

    @property
    def hit(self) -> bool:
        return self.status == "hit"


def _hermite(p0, v0, p1, v1, dt, s):
    """Cubic Hermite position and velocity at s in [0, 1] of a segment of length dt."""
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    p = h00 * p0 + h10 * dt * v0 + h01 * p1 + h11 * dt * v1
    v = (d00 * p0 + d10 * dt * v0 + d01 * p1 + d11 * dt * v1) / dt
    return p, v


def _hermite_root(p0, v0, p1, v1, dt, level):
    """s in [0, 1] where the cubic Hermite of a scalar coordinate equals level (it brackets it)."""
    # (in Python floats: the same IEEE operations as numpy's scalars, several times faster)
    p0, v0, p1, v1, dt, level = float(p0), float(v0), float(p1), float(v1), float(dt), float(level)
    # coefficients of a s^3 + b s^2 + c s + d
    a = 2 * p0 + dt * v0 - 2 * p1 + dt * v1
    b = -3 * p0 - 2 * dt * v0 + 3 * p1 - dt * v1
    c = dt * v0
    d = p0 - level
    lo, hi = 0.0, 1.0
    f_lo = d
    s = 0.5
    for _ in range(200):  # bisection to full precision (a Newton polish follows)
        s = 0.5 * (lo + hi)
        f = ((a * s + b) * s + c) * s + d
        if (f > 0) == (f_lo > 0):
            lo, f_lo = s, f
        else:
            hi = s
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def level_crossing(p0, v0, p1, v1, t0: float, dt: float, axis: int, level: float):
    """Where the object's path over one segment [t0, t0 + dt] crosses `level` in coordinate `axis`
    (0: x, 1: y): the cubic Hermite interpolant of the end positions p0, p1 and velocities v0, v1
    (2-vectors), which brackets the level. Returns (t, p): the instant and the position there.
    The plant finds the hit on the plane x = target_x_m and the landing on the floor with it; so do
    cosim.animate and cosim.report from a recorded trace."""
    s = _hermite_root(p0[axis], v0[axis], p1[axis], v1[axis], dt, level)
    p, _ = _hermite(p0, v0, p1, v1, dt, s)
    return t0 + s * dt, p


def flight_event(p0, v0, p1, v1, t0: float, dt: float, target_x: float, floor_y: float, away: bool):
    """What ends the flight within one segment [t0, t0 + dt] of the object's path (end positions
    p0, p1, velocities v0, v1): ("hit", t, p) where it crosses the plane x = target_x above the
    floor (never when `away`: released with no velocity towards the plane), else ("landed", t, p)
    where it goes below floor_y, else None. The plant decides each internal step with it;
    cosim.animate decides the segments of a recorded trace with it."""
    if not away and (p0[0] - target_x) * (p1[0] - target_x) <= 0.0 and p1[0] != p0[0]:
        # plane crossed in this segment; the floor may have come first
        t, p = level_crossing(p0, v0, p1, v1, t0, dt, 0, target_x)
        if p[1] >= floor_y:
            return "hit", t, p
    if p1[1] < floor_y:
        if p0[1] >= floor_y:
            t, p = level_crossing(p0, v0, p1, v1, t0, dt, 1, floor_y)
        else:
            p, _ = _hermite(p0, v0, p1, v1, dt, 0.0)
            t = t0 + 0.0 * dt
        return "landed", t, p
    return None


def drag_constant(c: PlantConfig) -> float:
    """k (1/m) of the object's quadratic drag acceleration -k |v| v (0 without air_drag)."""
    return (0.5 * c.air_density_kg_per_m3 * c.drag_coefficient * math.pi
            * (0.5 * c.object_diameter_m) ** 2 / c.object_mass_kg) if c.air_drag else 0.0


class ArmPlant:
    """The throwing arm: build once, reset, then step in chunks (see plant/README.md)."""

    def __init__(self, config: Optional[PlantConfig] = None):
        self._mbs = None  # built by the first reset, restarted by the later ones
        self._in_run = False  # inside run_samples: the solver is running
        self._apply(config if config is not None else PlantConfig())
        self.reset()

    def configure(self, config: PlantConfig) -> None:
        """Take another configuration (e.g. the next throw's disturbance realisation) and reset,
        reusing the Exudyn system when only parameter values change (same internal step, same
        friction elements, same drag setting); otherwise it is rebuilt. Either way the next
        throw is bit-identical to one of ArmPlant(config) (tests/plant/test_plant_interface.py)."""
        self._not_in_run("configure")
        old = self.system_key(self.config)
        self._apply(config)
        if old != self.system_key(self.config):
            self._mbs = None
        elif self._mbs is not None:
            self._set_parameters()
        self.reset()

    @classmethod
    def system_key(cls, config: PlantConfig) -> tuple:
        """What configure() rebuilds the Exudyn system for when it changes (the internal step,
        which friction elements exist, the drag); configurations with the same key only change
        values in it. (config valid: PlantConfig.validate.)"""
        return (choose_numerics(config).internal_step_s, cls._friction_shape(config), config.air_drag)

    @staticmethod
    def _friction_shape(c: PlantConfig) -> tuple:
        return (c.shoulder_viscous_Nms_per_rad > 0 or c.shoulder_coulomb_Nm > 0,
                c.elbow_viscous_Nms_per_rad > 0 or c.elbow_coulomb_Nm > 0)

    def _apply(self, config: PlantConfig) -> None:
        self.config = config.validate()
        c = self.config
        self.numerics: Numerics = choose_numerics(c)
        """The internal step and friction band this plant integrates with, and why."""
        self._h_nominal = self.numerics.internal_step_s
        self._hi = self._h_nominal   # the step of the current chunk (advance() may take a divisor)
        self._t0 = 0.0               # time at which the current step took over (t = t0 + n h)
        self._max_arm_rate = min(MAX_RATE, MAX_ANGLE_PER_STEP / self._hi)
        self._ideal_encoders = c.encoder_counts_per_rev == 0 and c.encoder_noise_rad == 0.0
        self._enc_quantum = (_TWO_PI / c.encoder_counts_per_rev if c.encoder_counts_per_rev
                             else 0.0)
        self._drag_k = drag_constant(c)

    def _set_parameters(self) -> None:
        """The new configuration's values into the existing Exudyn objects (what _build sets from
        the config; the link data follow in _restart)."""
        c, mbs = self.config, self._mbs
        mbs.SetObjectParameter(self._tree, "gravity", [0.0, -c.gravity_m_per_s2, 0.0])
        mbs.SetObjectParameter(self._tree, "jointOffsets",
                               exu.Vector3DList([[0, 0, 0], [c.link1_length_m, 0, 0], [0, 0, 0]]))
        mbs.SetObjectParameter(self._belt, "stiffness", c.belt_stiffness_Nm_per_rad)
        mbs.SetObjectParameter(self._belt, "damping", c.belt_damping_Nms_per_rad)
        v_reg = self.numerics.friction_regularisation_rad_per_s
        for obj, D, F in zip(self._friction, *self._friction_values(c)):
            mbs.SetObjectParameter(obj, "damping", D)
            mbs.SetObjectParameter(obj, "dynamicFrictionForce", F)
            mbs.SetObjectParameter(obj, "frictionProportionalZone", v_reg)
        mbs.SetObjectParameter(self._mass_point, "mass", c.object_mass_kg)

    @staticmethod
    def _friction_values(c: PlantConfig) -> tuple:
        """(viscous, Coulomb) of the friction elements that exist, shoulder first."""
        pairs = [(D, F) for D, F in ((c.shoulder_viscous_Nms_per_rad, c.shoulder_coulomb_Nm),
                                     (c.elbow_viscous_Nms_per_rad, c.elbow_coulomb_Nm))
                 if D > 0 or F > 0]
        return [d for d, _ in pairs], [f for _, f in pairs]

    # ------------------------------------------------------------------------------- building
    def _link2_inertia(self, held: bool):
        """Mass, COM distance from the elbow and COM inertia of link 2 + hand (+ object)."""
        c = self.config
        mp = c.hand_mass_kg + (c.object_mass_kg if held else 0.0)
        m = c.link2_mass_kg + mp
        com = (c.link2_mass_kg * c.link2_com_m + mp * c.link2_length_m) / m
        J = (c.link2_inertia_com_kgm2 + c.link2_mass_kg * (c.link2_com_m - com) ** 2
             + mp * (c.link2_length_m - com) ** 2)
        return m, com, J

    def _tree_links(self, held: bool):
        c = self.config
        m2, com2, J2 = self._link2_inertia(held)
        J1 = c.link1_inertia_com_kgm2 + c.rotor1_inertia_kgm2  # rotor 1 on the shoulder axis
        Jr = c.rotor2_inertia_kgm2
        # A rotor's mass sits on its axis at the base and does not enter the dynamics; the tree
        # needs a positive mass per link, so 1 kg is put there.
        masses = [c.link1_mass_kg, m2, 1.0]
        coms = exu.Vector3DList([[c.link1_com_m, 0, 0], [com2, 0, 0], [0, 0, 0]])
        inertias = exu.Matrix3DList([np.diag([J1, J1, J1]), np.diag([J2, J2, J2]),
                                     np.diag([Jr, Jr, Jr])])
        return masses, coms, inertias

    def _build(self, q_init, v_init):
        c = self.config
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        masses, coms, inertias = self._tree_links(held=True)
        node = mbs.AddNode(NodeGenericODE2(referenceCoordinates=[0.0] * 3,
                                           initialCoordinates=list(q_init),
                                           initialCoordinates_t=list(v_init),
                                           numberOfODE2Coordinates=3))
        I3 = np.eye(3)
        tree = mbs.AddObject(ObjectKinematicTree(
            nodeNumber=node, gravity=[0.0, -c.gravity_m_per_s2, 0.0],
            jointTypes=[exu.JointType.RevoluteZ] * 3, linkParents=[-1, 0, 0],
            jointTransformations=exu.Matrix3DList([I3, I3, I3]),
            jointOffsets=exu.Vector3DList([[0, 0, 0], [c.link1_length_m, 0, 0], [0, 0, 0]]),
            linkInertiasCOM=inertias, linkCOMs=coms, linkMasses=masses,
            jointForceVector=[0.0, 0.0, 0.0]))
        ground = mbs.AddNode(NodePointGround())
        mg = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        mq = [mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=i)) for i in range(3)]
        # belt: force k (q2 - q1 - 0) + d (q2' - q1'), twist = q2 - q1 = phi_m2 - theta2
        self._belt = mbs.AddObject(CoordinateSpringDamper(markerNumbers=[mq[1], mq[2]],
                                                          stiffness=c.belt_stiffness_Nm_per_rad,
                                                          damping=c.belt_damping_Nms_per_rad))
        v_reg = self.numerics.friction_regularisation_rad_per_s
        self._friction = []
        for marker, D, F in ((mq[0], c.shoulder_viscous_Nms_per_rad, c.shoulder_coulomb_Nm),
                             (mq[1], c.elbow_viscous_Nms_per_rad, c.elbow_coulomb_Nm)):
            if D > 0 or F > 0:
                self._friction.append(mbs.AddObject(CoordinateSpringDamperExt(
                    markerNumbers=[mg, marker], stiffness=0.0, damping=D,
                    dynamicFrictionForce=F, staticFrictionOffsetForce=0.0,
                    viscousFrictionFactor=0.0, frictionProportionalZone=v_reg)))
        pnode = mbs.AddNode(NodePoint2D(referenceCoordinates=[0.0, 0.0],
                                        initialCoordinates=[0.0, 0.0],
                                        initialVelocities=[0.0, 0.0]))
        self._mass_point = mbs.AddObject(MassPoint2D(mass=c.object_mass_kg, nodeNumber=pnode))
        pmarker = mbs.AddMarker(MarkerNodePosition(nodeNumber=pnode))
        if c.air_drag:
            load = mbs.AddLoad(LoadForceVector(markerNumber=pmarker, loadVector=[0.0, 0.0, 0.0],
                                               loadVectorUserFunction=self._drag_load))
        else:
            load = mbs.AddLoad(LoadForceVector(markerNumber=pmarker, loadVector=[0.0, 0.0, 0.0]))
        mbs.Assemble()

        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.solverType = exu.DynamicSolverType.RK44
        ti.automaticStepSize = False
        # (never lengthen a step after 10 good ones: the chunks' steps are all h but the last
        # of a call, which is never followed by another in the same call; run_samples relies on it)
        ti.adaptiveStepRecoverySteps = 2**31 - 1
        ti.reuseConstantMassMatrix = False  # the tree's mass matrix depends on the elbow angle
        ti.startTime = 0.0
        ti.endTime = self._hi
        ti.numberOfSteps = 1
        ti.verboseMode = 0
        ti.explicit.computeEndOfStepAccelerations = False
        ti.explicit.computeMassMatrixInversePerBody = True  # small dense blocks: fastest here
        ss.linearSolver.solverType = exu.LinearSolverType.EXUdense
        ss.parallel.numberOfThreads = 1
        ss.solution.file.write = False
        ss.solution.sensors.active = False
        solver = exu.MainSolverExplicit()
        solver.InitializeSolver(mbs, ss)

        self._SC, self._mbs, self._ss, self._solver = SC, mbs, ss, solver
        self._tree, self._load, self._pnode, self._node = tree, load, pnode, node
        self._sd = mbs.systemData
        self._iq = mbs.GetNodeODE2Index(node)
        self._ip = mbs.GetNodeODE2Index(pnode)

    def _restart(self, q_init) -> None:
        """Back to the state _build leaves, without rebuilding the system (a rebuild costs ten
        times as much): held-object link data, zero torque and load, initial coordinates, time
        settings, then the solver initialised afresh. Gives bit-identical throws to a new plant
        (tests/plant/test_plant_interface.py)."""
        mbs, tree = self._mbs, self._tree
        masses, coms, inertias = self._tree_links(held=True)
        mbs.SetObjectParameter(tree, "linkMasses", masses)
        mbs.SetObjectParameter(tree, "linkCOMs", coms)
        mbs.SetObjectParameter(tree, "linkInertiasCOM", inertias)
        mbs.SetObjectParameter(tree, "jointForceVector", [0.0, 0.0, 0.0])
        mbs.SetLoadParameter(self._load, "loadVector", [0.0, 0.0, 0.0])
        mbs.SetNodeParameter(self._node, "initialCoordinates", list(q_init))
        mbs.SetNodeParameter(self._node, "initialCoordinates_t", [0.0, 0.0, 0.0])
        mbs.Assemble()
        ti = self._ss.timeIntegration
        ti.startTime = 0.0
        ti.endTime = self._hi
        ti.numberOfSteps = 1
        self._solver.InitializeSolver(mbs, self._ss)

    def _drag_load(self, mbs, t, load):
        """Gravity plus quadratic drag on the flying object (user function, only with air_drag)."""
        if not self._flying_phys:
            return [0.0, 0.0, 0.0]
        v = mbs.GetNodeOutput(self._pnode, exu.OutputVariableType.Velocity)
        vx, vy = v[0], v[1]
        sp = math.sqrt(vx * vx + vy * vy)
        m = self.config.object_mass_kg
        k = self._drag_k * m
        return [-k * sp * vx, -m * self.config.gravity_m_per_s2 - k * sp * vy, 0.0]

    # ---------------------------------------------------------------------------------- reset
    def reset(self, q0=(0.0, 0.0), preload_belt: bool = True) -> None:
        """Fresh start at time 0: at rest at q0 = (theta1, theta2) (rad, absolute), object held.

        preload_belt: start with the belt twisted by the static gravity load of link 2
        (twist = Mg2 cos(theta2) / k, as when a servo holds the arm at rest), so a torque
        tau = (Mg1 cos th1, Mg2 cos th2) keeps it at rest; False starts with zero twist.
        """
        self._not_in_run("reset")
        from .rigid import rigid_parameters
        c = self.config
        th1, th2 = float(q0[0]), float(q0[1])
        if not (math.isfinite(th1) and math.isfinite(th2)):
            raise ValueError(f"reset: q0 = {q0!r} must be finite (rad)")
        twist = (rigid_parameters(c)["Mg2"] * math.cos(th2) / c.belt_stiffness_Nm_per_rad
                 if preload_belt else 0.0)
        self._flying_phys = False
        self._hi, self._t0 = self._h_nominal, 0.0   # before _build/_restart: they use the step
        q_init = [th1, th2 - th1, th2 + twist - th1]
        if self._mbs is None:
            self._build(q_init, [0.0, 0.0, 0.0])
        else:
            self._restart(q_init)
        self._n = 0
        self._failed = None
        self._tau = (0.0, 0.0)
        self._release_cmd_t = None
        self._release_grid = None
        self._release_frac = 0.0
        self._release_time = None
        self._release_state = None
        self._status = "held"
        self._away = False
        self._result = FlightResult("held")
        self._rng = np.random.default_rng(c.encoder_noise_seed)
        self._noise, self._noise_i = [], 0
        q = self._sd.GetODE2Coordinates()
        self._q, self._v = q.copy(), np.zeros_like(q)
        self._update_sensors(at_rest=True)

    # ------------------------------------------------------------------------------ stepping
    @property
    def t(self) -> float:
        """Current time (s), n * numerics.internal_step_s (after an advance() with another step:
        the time that step took over plus n times it)."""
        return self._t0 + self._n * self._hi

    def step(self, tau, release: bool = False, h: Optional[float] = None,
             release_delay: float = 0.0) -> None:
        """Advance exactly h (default sample_period_s; a multiple of numerics.internal_step_s) with
        the torques tau = (tau1, tau2) (N m) held. release=True commands the release at
        t + release_delay (0 <= release_delay < h; 0: at the current time); the object leaves
        release_latency_s after the command. Later release commands are ignored."""
        n = self._chunk_steps(h)
        if self._failed is not None:
            raise PlantError(f"ArmPlant: {self._failed}; call reset() to start afresh")
        t1, t2 = self._torques(tau)
        delay = self._release_delay(release_delay, n * self._h_nominal)
        if self._hi != self._h_nominal:
            self._take_step(self._h_nominal)
        self._run(n, t1, t2, release, delay)

    def advance(self, tau, h: float, release: bool = False, release_delay: float = 0.0) -> None:
        """Advance by any h in (0, MAX_CHUNK_S] s, as step() does: a multiple of the internal step
        is exactly step(h) (same internal step, bit for bit); any other h is taken in n equal
        internal steps h / n with n = ceil(h / numerics.internal_step_s), the largest divisor of
        h that is no longer than the internal step (so within the step's accuracy and stability
        bounds, plant/README.md "Numerics"; the friction band stays). The FMU steps with it."""
        hn = self._h_nominal
        ok = isinstance(h, numbers.Real) and not isinstance(h, bool) and math.isfinite(h)
        if ok and 0.0 < h <= MAX_CHUNK_S * (1 + 1e-12):
            m = round(h / hn)
            if m >= 1 and abs(m * hn - h) <= 1e-9 * max(h, hn):
                self.step(tau, release=release, h=h, release_delay=release_delay)
                return
        n = math.ceil(h / hn * (1 - 1e-12)) if ok and 0.0 < h <= MAX_CHUNK_S * (1 + 1e-12) else 0
        if not 1 <= n <= MAX_STEPS_PER_CALL:
            raise ValueError(f"advance: h = {h!r} s is invalid; allowed: (0, {MAX_CHUNK_S:g}] s "
                             f"(at most {MAX_STEPS_PER_CALL} internal steps of at most "
                             f"{hn:.6g} s)")
        if self._failed is not None:
            raise PlantError(f"ArmPlant: {self._failed}; call reset() to start afresh")
        t1, t2 = self._torques(tau)
        delay = self._release_delay(release_delay, float(h))
        hi = float(h) / n
        if hi != self._hi:
            self._take_step(hi)
        self._run(n, t1, t2, release, delay)

    def _take_step(self, hi: float) -> None:
        """Integrate on with internal step hi from now on: the time so far becomes the new
        origin, and a commanded release not yet reached is put on the new grid."""
        t = self.t
        self._t0, self._n, self._hi = t, 0, hi
        self._solver.it.maxStepSize = hi    # SolveSteps takes this step (InitializeSolver set it)
        if self._release_grid is not None:
            offset = self._release_cmd_t + self.config.release_latency_s - t
            k = max(0, math.floor(offset / hi + 1e-9))
            self._release_grid = k
            frac = offset - k * hi
            self._release_frac = frac if frac > 1e-12 else 0.0

    def _run(self, n: int, t1: float, t2: float, release: bool, delay: float) -> None:
        """n internal steps of the current step with the torques held (step, advance)."""
        self._not_in_run("step")
        if release and self._release_cmd_t is None:
            self._command_release(delay)
        if (t1, t2) != self._tau:
            self._mbs.SetObjectParameter(self._tree, "jointForceVector", [t1 + t2, 0.0, t2])
            self._tau = (t1, t2)
        n_end = self._n + n
        while self._n < n_end:
            seg = n_end - self._n
            if self._status == "held" and self._release_grid is not None:
                if self._n == self._release_grid:
                    self._detach()
                    continue
                seg = min(seg, self._release_grid - self._n)
            if self._status == "pending" and self._near_plane(seg):
                seg = 1
            self._advance(seg)
        self._check_state(t1, t2)
        self._update_sensors()

    def _check_state(self, t1: float, t2: float) -> None:
        """PlantError if the state is non-finite or ran away (after each chunk)."""
        i = self._iq
        vl, ql = self._v.tolist(), self._q.tolist()
        if _state_within_bounds(ql, vl, i, self._max_arm_rate):
            return
        q, v = self._q, self._v
        what = "ran away" if all(math.isfinite(x) for x in vl + ql) else "became non-finite"
        self._failed = (
            f"the state {what} at t = {self.t:.6g} s under tau = ({t1!r}, {t2!r}) N m: "
            f"theta1 = {q[i]:.6g}, theta2 = {q[i] + q[i + 1]:.6g}, phi_m2 = {q[i] + q[i + 2]:.6g}"
            f" rad, rates {v[i]:.6g}, {v[i] + v[i + 1]:.6g}, {v[i] + v[i + 2]:.6g} rad/s, object "
            f"({q[self._ip]:.6g}, {q[self._ip + 1]:.6g}) m; allowed: joint rates <= "
            f"{self._max_arm_rate:.4g} rad/s ({MAX_ANGLE_PER_STEP} rad per internal step), object "
            f"speed <= {MAX_RATE:g} m/s, |coordinate| <= {MAX_COORDINATE:g} rad or m")
        raise PlantError(f"ArmPlant: {self._failed}")

    def _chunk_steps(self, h) -> int:
        """The number of internal steps in a chunk of h seconds (ValueError naming h)."""
        hi = self._h_nominal
        h_max = min(MAX_CHUNK_S, MAX_STEPS_PER_CALL * hi)
        if h is None:
            h = self.config.sample_period_s
        ok = isinstance(h, numbers.Real) and not isinstance(h, bool) and math.isfinite(h)
        n = round(h / hi) if ok and 0.0 < h <= h_max * (1 + 1e-12) else 0
        if n < 1 or abs(n * hi - h) > 1e-9 * max(h, hi):
            raise ValueError(f"step: h = {h!r} s is invalid; allowed: a multiple of the internal "
                             f"step {hi:.6g} s (plant.numerics) in [{hi:.6g}, {h_max:g}] s")
        return n

    @staticmethod
    def _torques(tau) -> tuple:
        try:
            t1, t2 = (float(x) for x in tau)
        except (TypeError, ValueError):
            raise ValueError(f"step: tau = {tau!r} must be two numbers (N m)") from None
        if not (math.isfinite(t1) and math.isfinite(t2)):
            raise ValueError(f"step: tau = {tuple(tau)!r} must be finite (N m)")
        return t1, t2

    @staticmethod
    def _release_delay(d, h: float) -> float:
        ok = isinstance(d, numbers.Real) and not isinstance(d, bool) and math.isfinite(d)
        if not (ok and 0.0 <= d < h):
            raise ValueError(f"step: release_delay = {d!r} s is invalid; allowed: [0, h = {h:.6g})"
                             f" s, the time after the current one at which the hand opens")
        return float(d)

    def _not_in_run(self, what: str) -> None:
        if self._in_run:
            raise RuntimeError(f"ArmPlant.{what} is not allowed inside run_samples' on_sample (the "
                               f"solver is running); on_sample returns the chunk's inputs instead")

    def run_samples(self, n_samples: int, on_sample, h: Optional[float] = None) -> int:
        """Up to n_samples chunks of h (default sample_period_s), each with the inputs that
        `on_sample(k)` returns for chunk k: (tau1, tau2, release, release_delay), or None to stop
        before chunk k. Returns the number of chunks taken. The same, bit for bit, as

            for k in range(n_samples):
                u = on_sample(k)
                if u is None: break
                plant.step(u[:2], u[2], h, release_delay=u[3])

        (on_sample reads sensors(), state(), flight_result() as they are at the start of chunk
        k), but in one call of Exudyn's solver for all the chunks: on_sample is called from a
        post-step function at each chunk's start (tests/plant/test_plant_run_samples.py). An
        exception of on_sample, or a PlantError, stops the run at that chunk's start and is
        raised from here; the plant stays as the loop above would leave it then."""
        m = self._chunk_steps(h)
        hn = self._h_nominal
        ok = isinstance(n_samples, numbers.Integral) and not isinstance(n_samples, bool)
        if not (ok and 0 <= n_samples and n_samples * m <= MAX_STEPS_PER_RUN):
            raise ValueError(f"run_samples: n_samples = {n_samples!r} is invalid; allowed: an "
                             f"integer in [0, {MAX_STEPS_PER_RUN // m}] (at most "
                             f"{MAX_STEPS_PER_RUN} internal steps of {hn:.6g} s)")
        if self._failed is not None:
            raise PlantError(f"ArmPlant: {self._failed}; call reset() to start afresh")
        self._not_in_run("run_samples")
        if n_samples == 0:
            return 0
        self._in_run = True
        try:
            return _run_in_solver(self, int(n_samples), m, on_sample)
        finally:
            self._in_run = False

    def finish_flight(self, chunk: Optional[float] = None) -> FlightResult:
        """Step on with zero torque until the flight has an outcome (hit/landed/away/timeout);
        returns flight_result(). Releases the object now if it has not been released. The flight
        ends at the latest flight_time_max_s after the release, so the loop is bounded."""
        if self._release_cmd_t is None:
            self._command_release()
        h = self.config.sample_period_s if chunk is None else chunk
        c = self.config
        bound = c.release_latency_s + c.flight_time_max_s + 2.0 * h
        n_max = 2 + math.ceil(bound / h) if isinstance(h, (int, float)) and h > 0 else 1
        for _ in range(n_max):
            if self._result.status not in ("held", "pending"):
                return self._result
            self.step((0.0, 0.0), h=chunk)
        if self._result.status in ("held", "pending"):
            raise PlantError(f"ArmPlant.finish_flight: no outcome after {n_max} chunks of {h} s "
                             f"(latency + flight_time_max_s = {bound:g} s); status "
                             f"{self._result.status!r}")
        return self._result

    def _advance(self, seg: int) -> None:
        """seg internal steps; time stays n * h_int (no accumulation)."""
        it = self._solver.it
        t0 = self._t0 + self._n * self._hi
        it.startTime = t0
        it.currentTime = t0
        it.endTime = self._t0 + (self._n + seg) * self._hi
        it.numberOfSteps = seg
        q_old, v_old = self._q, self._v
        self._solver.SolveSteps(self._mbs, self._ss)
        self._n += seg
        self._q = self._sd.GetODE2Coordinates()
        self._v = self._sd.GetODE2Coordinates_t()
        if self._status == "pending":
            self._check_flight(q_old, v_old, seg * self._hi)

    # ------------------------------------------------------------------------------- release
    def _command_release(self, delay: float = 0.0) -> None:
        """The release command at t + delay: the object leaves at t + delay + latency, on the
        internal grid point k steps on plus a fraction of a step."""
        offset = delay + self.config.release_latency_s
        self._release_cmd_t = self.t + delay
        k = math.floor(offset / self._hi + 1e-9)
        self._release_grid = self._n + k
        frac = offset - k * self._hi
        self._release_frac = frac if frac > 1e-12 else 0.0
        self._result = FlightResult("held", release_command_time=self._release_cmd_t)

    def _hand(self, q, v):
        c = self.config
        i = self._iq
        th1, th2 = q[i], q[i] + q[i + 1]
        w1, w2 = v[i], v[i] + v[i + 1]
        l1, l2 = c.link1_length_m, c.link2_length_m
        c1, s1, c2, s2 = math.cos(th1), math.sin(th1), math.cos(th2), math.sin(th2)
        return (np.array([l1 * c1 + l2 * c2, l1 * s1 + l2 * s2]),
                np.array([-l1 * s1 * w1 - l2 * s2 * w2, l1 * c1 * w1 + l2 * c2 * w2]))

    def _detach(self) -> None:
        """The object leaves the hand at t_rel = release command + latency.

        On the grid: its state is the hand's (its velocity plus the gripper's kick,
        release_kick_x/y_m_per_s, if any). Between grid points t_a < t_rel < t_b: the arm is
        stepped to t_b (still carrying the object), the hand state at t_rel is the cubic Hermite
        interpolant of the hand's positions and velocities at t_a, t_b, and the object is carried
        from t_rel to t_b ballistically (gravity and, if on, the drag at t_rel; < 1 internal step).
        The object's mass leaves link 2 at t_b (it is carried at most one internal step longer).
        """
        p_a, v_a = self._hand(self._q, self._v)
        if self._release_frac == 0.0:
            self._detach_at(p_a, v_a, None)
        else:
            self._advance(1)
            self._detach_at(p_a, v_a, self._hand(self._q, self._v))

    def _detach_at(self, p_a, v_a, hand_b) -> None:
        """_detach from the hand's state (p_a, v_a) at the grid point t_a at or before the release
        and, for a release between grid points, hand_b = (p_b, v_b) one internal step later (the
        plant stands there); hand_b None: the release is on the grid, at t_a = now."""
        c = self.config
        if hand_b is None:
            p, v = p_a, v_a
            if c.release_kick_x_m_per_s or c.release_kick_y_m_per_s:
                v = v + np.array([c.release_kick_x_m_per_s, c.release_kick_y_m_per_s])
            t_rel = self.t
            p_set, v_set = p, v
        else:
            p_b, v_b = hand_b
            s = self._release_frac / self._hi
            p, v = _hermite(p_a, v_a, p_b, v_b, self._hi, s)
            if c.release_kick_x_m_per_s or c.release_kick_y_m_per_s:
                v = v + np.array([c.release_kick_x_m_per_s, c.release_kick_y_m_per_s])
            t_rel = self._release_cmd_t + c.release_latency_s
            dt = self.t - t_rel
            acc = np.array([0.0, -c.gravity_m_per_s2])
            if c.air_drag:
                acc = acc - self._drag_k * math.hypot(v[0], v[1]) * v
            p_set, v_set = p + v * dt + 0.5 * acc * dt * dt, v + acc * dt
        masses, coms, inertias = self._tree_links(held=False)
        mbs = self._mbs
        mbs.SetObjectParameter(self._tree, "linkMasses", masses)
        mbs.SetObjectParameter(self._tree, "linkCOMs", coms)
        mbs.SetObjectParameter(self._tree, "linkInertiasCOM", inertias)
        q, v_all = self._q.copy(), self._v.copy()
        q[self._ip:self._ip + 2] = p_set
        v_all[self._ip:self._ip + 2] = v_set
        self._sd.SetODE2Coordinates(q, exu.ConfigurationType.Current)
        self._sd.SetODE2Coordinates_t(v_all, exu.ConfigurationType.Current)
        self._q, self._v = q, v_all
        self._flying_phys = True
        if not c.air_drag:
            mbs.SetLoadParameter(self._load, "loadVector",
                                 [0.0, -c.object_mass_kg * c.gravity_m_per_s2, 0.0])
        self._release_time = t_rel
        self._release_state = (float(p[0]), float(p[1]), float(v[0]), float(v[1]))
        self._release_grid = None
        toward = (c.target_x_m - p[0]) * v[0] > 0.0
        self._away = not toward
        self._status = "pending"
        self._result = FlightResult(self._status, release_time=t_rel,
                                    release_state=self._release_state,
                                        release_command_time=self._release_cmd_t)
        # the crossing could already lie between t_rel and the grid point
        if toward and self.t > t_rel and (p_set[0] - c.target_x_m) * (p[0] - c.target_x_m) <= 0.0:
            self._finish_hit(p, v, p_set, v_set, t_rel, self.t - t_rel)

    # -------------------------------------------------------------------------------- flight
    def _obj(self, q, v):
        i = self._ip
        return np.array([q[i], q[i + 1]]), np.array([v[i], v[i + 1]])

    def _near_plane(self, seg: int) -> bool:
        """Could the object reach the plane within seg internal steps (x moves at most |x'| t)?"""
        if self._status != "pending" or self._away:
            return False
        i = self._ip
        return (abs(self.config.target_x_m - float(self._q[i]))
                <= abs(float(self._v[i])) * (seg + 1) * self._hi)

    def _check_flight(self, q_old, v_old, dt) -> None:
        c = self.config
        i = self._ip
        x0, x1, y1 = float(q_old[i]), float(self._q[i]), float(self._q[i + 1])
        if ((self._away or (x0 - c.target_x_m) * (x1 - c.target_x_m) > 0.0 or x1 == x0)
                and y1 >= c.floor_y_m):
            # flight_event finds nothing in this segment (no plane crossed, not below the floor)
            if self.t - self._release_time > c.flight_time_max_s:
                self._flight_timeout(self._obj(self._q, self._v)[0])
            return
        p0, v0 = self._obj(q_old, v_old)
        p1, v1 = self._obj(self._q, self._v)
        t0 = self.t - dt
        event = flight_event(p0, v0, p1, v1, t0, dt, c.target_x_m, c.floor_y_m, self._away)
        if event is not None and event[0] == "hit":
            self._finish_hit(p0, v0, p1, v1, t0, dt)
            return
        if event is not None:
            _, end_t, p = event
            status = "away" if self._away else "landed"
            self._status = status
            self._result = FlightResult(status, end_x=float(p[0]), end_y=float(p[1]),
                                        end_t=end_t, release_time=self._release_time,
                                        release_state=self._release_state,
                                        release_command_time=self._release_cmd_t)
            self._stop_object()
            return
        if self.t - self._release_time > c.flight_time_max_s:
            self._flight_timeout(p1)

    def _flight_timeout(self, p1) -> None:
        self._status = "away" if self._away else "timeout"
        self._result = FlightResult(self._status, end_x=float(p1[0]), end_y=float(p1[1]),
                                    end_t=self.t, release_time=self._release_time,
                                    release_state=self._release_state,
                                    release_command_time=self._release_cmd_t)
        self._stop_object()

    def _finish_hit(self, p0, v0, p1, v1, t0, dt) -> None:
        c = self.config
        t_hit, p = level_crossing(p0, v0, p1, v1, t0, dt, 0, c.target_x_m)
        y = float(p[1])
        self._status = "hit"
        self._result = FlightResult("hit", y_hit=y, target_error=c.target_y_m - y,
                                    t_hit=t_hit, end_x=c.target_x_m, end_y=y,
                                    end_t=t_hit, release_time=self._release_time,
                                    release_state=self._release_state,
                                        release_command_time=self._release_cmd_t)
        self._stop_object()

    def _stop_object(self) -> None:
        """Freeze the object where it is (it has hit the plane or the floor)."""
        self._flying_phys = False
        self._mbs.SetLoadParameter(self._load, "loadVector", [0.0, 0.0, 0.0])
        v = self._v.copy()
        v[self._ip:self._ip + 2] = 0.0
        self._sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Current)
        self._v = v

    # ------------------------------------------------------------------------------- outputs
    def _normal(self) -> float:
        """The encoder noise generator's next standard normal draw (drawn NOISE_BLOCK at a time:
        the same sequence as one draw per call, at a tenth of the cost)."""
        i = self._noise_i
        if i == len(self._noise):
            self._noise = self._rng.standard_normal(NOISE_BLOCK).tolist()
            i = 0
        self._noise_i = i + 1
        return self._noise[i]

    def _measure(self, angle: float) -> float:
        c = self.config
        if c.encoder_noise_rad > 0.0:
            angle = angle + c.encoder_noise_rad * self._normal()
        if self._enc_quantum:
            angle = math.floor(angle / self._enc_quantum) * self._enc_quantum
        return angle

    def _update_sensors(self, at_rest: bool = False) -> None:
        i = self._iq
        if self._ideal_encoders:
            q, v = self._q, self._v
            self._sensors = (float(q[i]), float(q[i] + q[i + 2]), float(v[i]), float(v[i] + v[i + 2]))
            return
        self._sensors_at(self._q.tolist(), self._v.tolist(),
                         None if at_rest else self._sd.GetODE2Coordinates_tt().tolist())

    def _sensors_at(self, q: list, v: list, a) -> None:
        """_update_sensors for real encoders from the state as lists of floats (the same IEEE
        operations as on numpy's scalars, a few times faster) and a: the accelerations (None: at
        rest)."""
        i = self._iq
        th1, phi = q[i], q[i] + q[i + 2]
        # the drive's previous reading, a window w ago: backward Taylor step from the end state
        # with the accelerations of the last RK4 stage (plant/README.md, "sensors")
        w = self.config.encoder_rate_window_s
        if a is None:
            p1, p2 = th1, phi
        else:
            hw = 0.5 * w * w
            p1 = th1 - v[i] * w + a[i] * hw
            p2 = phi - (v[i] + v[i + 2]) * w + (a[i] + a[i + 2]) * hw
        sd, quantum = self.config.encoder_noise_rad, self._enc_quantum
        if sd > 0.0 and quantum and self._noise_i + 4 <= len(self._noise):
            # _measure of the four readings, in its order, inline (the sensors' hot path)
            j, noise, floor = self._noise_i, self._noise, math.floor
            self._noise_i = j + 4
            m1 = floor((th1 + sd * noise[j]) / quantum) * quantum
            m2 = floor((phi + sd * noise[j + 1]) / quantum) * quantum
            p1 = floor((p1 + sd * noise[j + 2]) / quantum) * quantum
            p2 = floor((p2 + sd * noise[j + 3]) / quantum) * quantum
        else:
            m1, m2 = self._measure(th1), self._measure(phi)
            p1, p2 = self._measure(p1), self._measure(p2)
        self._sensors = (m1, m2, (m1 - p1) / w, (m2 - p2) / w)

    def sensors(self) -> tuple:
        """(theta1_m, theta2_m, omega1_m, omega2_m) at the current time: the encoder angles of
        motor 1 (= theta1) and motor 2 (= the rotor angle phi_m2, not link 2) in rad and their
        rates in rad/s. Ideal encoders (no resolution, no noise): true angles and rates. Otherwise
        each reading is quantised (floor to a count) after noise, and the rate is the drive's
        difference of its last two readings, config.encoder_rate_window_s apart."""
        return self._sensors

    def state(self) -> PlantState:
        """The true state at the current time."""
        q, v, i = self._q, self._v, self._iq
        th1, th2, phi = q[i], q[i] + q[i + 1], q[i] + q[i + 2]
        ph, vh = self._hand(q, v)
        if self._release_time is None:
            po, vo = ph, vh
        else:
            po, vo = self._obj(q, v)
        return PlantState(
            t=self.t, theta1=float(th1), theta2=float(th2), rotor2_angle=float(phi),
            omega1=float(v[i]), omega2=float(v[i] + v[i + 1]), rotor2_rate=float(v[i] + v[i + 2]),
            belt_twist=float(q[i + 2] - q[i + 1]),
            hand_x=float(ph[0]), hand_y=float(ph[1]), hand_xdot=float(vh[0]), hand_ydot=float(vh[1]),
            object_x=float(po[0]), object_y=float(po[1]), object_xdot=float(vo[0]),
            object_ydot=float(vo[1]), released=self._release_time is not None,
            release_time=self._release_time, flight_status=self._status,
            release_command_time=self._release_cmd_t)

    def accelerations_at(self, angles, rates, tau) -> np.ndarray:
        """Diagnostic: Exudyn's accelerations (theta1'', theta2'', phi_m2'') in rad/s^2 at the
        given absolute angles (theta1, theta2, phi_m2), rates and torques (tau1, tau2), object
        held or not as now. It overwrites the current state: call reset() afterwards."""
        self._not_in_run("accelerations_at")
        th1, th2, ph = (float(a) for a in angles)
        w1, w2, wp = (float(a) for a in rates)
        q, v, i = self._q.copy(), self._v.copy(), self._iq
        q[i:i + 3] = [th1, th2 - th1, ph - th1]
        v[i:i + 3] = [w1, w2 - w1, wp - w1]
        self._sd.SetODE2Coordinates(q, exu.ConfigurationType.Current)
        self._sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Current)
        self._mbs.SetObjectParameter(self._tree, "jointForceVector",
                                     [tau[0] + tau[1], 0.0, tau[1]])
        self._tau = (float(tau[0]), float(tau[1]))
        s = self._solver
        s.ComputeMassMatrix(self._mbs)
        s.ComputeODE2RHS(self._mbs)
        a = np.linalg.solve(s.GetSystemMassMatrix()[i:i + 3, i:i + 3], s.GetSystemResidual()[i:i + 3])
        return np.array([a[0], a[0] + a[1], a[0] + a[2]])

    def flight_result(self) -> FlightResult:
        """The throw's outcome so far (see FlightResult); call finish_flight() to fly it out."""
        return self._result




def _run_in_solver(p: ArmPlant, n_samples: int, m: int, on_sample) -> int:
    """ArmPlant.run_samples: the chunks of step() and their segments as ArmPlant._run chooses
    them (up to the release's grid point, one step more for a release between grid points,
    single steps near the plane, the flight checked after each segment), decided at the
    segments' ends by a post-step function while one SolveSteps call integrates every step.
    Each segment's steps are those of the SolveSteps call _advance would make for it (all h,
    and its last one cut short where that call's sum of steps passes its end time), so the
    steps, the checks and the states are those of the chunked loop, bit for bit
    (tests/plant/test_plant_run_samples.py)."""
    if p._hi != p._h_nominal:
        p._take_step(p._h_nominal)
    it, sd, mbs, tree = p._solver.it, p._sd, p._mbs, p._tree
    set_parameter = mbs.SetObjectParameter
    # the solver's own state vectors, read in place (copy=False: views of the current
    # configuration's coordinates, rates and accelerations, which the solver updates in place;
    # one Python call each per run instead of three per segment, about 3 us a sample)
    q_now = sd.GetODE2Coordinates(copy=False)
    v_now = sd.GetODE2Coordinates_t(copy=False)
    a_now = sd.GetODE2Coordinates_tt(copy=False)
    hi, t_origin, iq = p._hi, p._t0, p._iq
    ideal, rate_max = p._ideal_encoders, p._max_arm_rate
    h_chunk = m * p._h_nominal
    isfinite = math.isfinite
    five = iq == 0 and p._ip == 3 and len(q_now) == 5 and rate_max <= MAX_RATE
    k = chunk_end = seg = left = 0
    t12 = (0.0, 0.0)
    detach_a = error = last_step = None

    def start_chunk() -> bool:
        """on_sample(k) and the start of step(): the checks, the release command, the torque.
        False: no chunk k (on_sample said stop, or the last one is done)."""
        nonlocal chunk_end, t12
        if k >= n_samples:
            return False
        u = on_sample(k)
        if u is None:
            return False
        t1, t2, release, delay = u
        if not (type(t1) is float and type(t2) is float and isfinite(t1 + t2)):
            t1, t2 = p._torques((t1, t2))
        if not (type(delay) is float and 0.0 <= delay < h_chunk):
            delay = p._release_delay(delay, h_chunk)
        t12 = (t1, t2)
        if release and p._release_cmd_t is None:
            p._command_release(delay)
        if t1 != p._tau[0] or t2 != p._tau[1]:
            set_parameter(tree, "jointForceVector", [t1 + t2, 0.0, t2])
            p._tau = (t1, t2)
        chunk_end = p._n + m
        return True

    def plan() -> None:
        """The next segment, as ArmPlant._run's loop chooses it; at a chunk's end the end of
        _run (the state check, the sensors) and the next chunk's start, or the run's end."""
        nonlocal k, seg, left, detach_a, last_step
        while True:
            n = p._n
            if n == chunk_end:
                ql, vl = q_now.tolist(), v_now.tolist()
                if five:
                    # _state_within_bounds written out for the arm's five coordinates (the
                    # tree's three, then the object's two): each one compared with its bound,
                    # which no NaN passes and no inf; if it fails, _check_state decides
                    q0, q1, q2, q3, q4 = ql
                    v0, v1, v2, v3, v4 = vl
                    if not (-rate_max <= v0 <= rate_max and -rate_max <= v1 <= rate_max
                            and -rate_max <= v2 <= rate_max and -MAX_RATE <= v3 <= MAX_RATE
                            and -MAX_RATE <= v4 <= MAX_RATE and -MAX_COORDINATE <= q0 <= MAX_COORDINATE
                            and -MAX_COORDINATE <= q1 <= MAX_COORDINATE and -MAX_COORDINATE <= q2 <= MAX_COORDINATE
                            and -MAX_COORDINATE <= q3 <= MAX_COORDINATE and -MAX_COORDINATE <= q4 <= MAX_COORDINATE):
                        p._check_state(*t12)        # raises, naming the state
                elif not _state_within_bounds(ql, vl, iq, rate_max):
                    p._check_state(*t12)            # raises, naming the state
                if ideal:
                    p._sensors = (ql[iq], ql[iq] + ql[iq + 2], vl[iq], vl[iq] + vl[iq + 2])
                else:
                    p._sensors_at(ql, vl, a_now.tolist())
                k += 1
                if not start_chunk():
                    it.endTime = it.currentTime     # the solver's loop ends after this step
                    return
            s = chunk_end - n
            if p._release_grid is not None and p._status == "held":
                if n == p._release_grid:
                    if p._release_frac == 0.0:
                        p._detach_at(*p._hand(p._q, p._v), None)
                        continue
                    detach_a = p._hand(p._q, p._v)
                    s = 1
                else:
                    s = min(s, p._release_grid - n)
            elif p._status == "pending" and p._near_plane(s):
                s = 1
            # The steps of a SolveSteps call of s steps (_advance(s)): with adaptiveStep
            # (Exudyn's default) its last step ends exactly at its end time, t0 + h + ... + h
            # (the solver's sum) may pass it, and then that step is the rest, which differs from
            # h in the last digit. The same sum here says which; that step alone gets its size
            # (set just before it, back to h after it); the others are the solver's own h.
            t0 = t_origin + n * hi
            end = t_origin + (n + s) * hi
            for _ in range(s - 1):
                t0 += hi
            last = end - t0 if t0 + hi > end else hi
            seg = left = s
            if last != hi:
                last_step = last
                if s == 1:
                    it.currentStepSize = last
            else:
                last_step = None
            return

    def post_step(mbs_, t) -> bool:
        nonlocal left, detach_a, error, last_step
        left -= 1
        if left:
            if left == 1 and last_step is not None:
                it.currentStepSize = last_step      # the segment's last step, the rest
            return True
        try:
            if last_step is not None:
                it.currentStepSize = hi
                last_step = None
            # the segment is done: what _advance and _detach do after their SolveSteps
            q_old, v_old = p._q, p._v
            p._n += seg
            p._q, p._v = q_now.copy(), v_now.copy()
            if detach_a is not None:
                p_a, v_a = detach_a
                detach_a = None
                p._detach_at(p_a, v_a, p._hand(p._q, p._v))
            elif p._status == "pending":
                p._check_flight(q_old, v_old, seg * hi)
            plan()
        except BaseException as exc:  # noqa: BLE001 - raised below, once the solver is out
            error = exc
            it.endTime = it.currentTime
        return True                 # (False would stop every later SolveSteps of this solver)

    if not start_chunk():
        return 0
    plan()
    # one solver call to the run's end and a step beyond (the run ends by moving its end time
    # to the current time); no step reaches the end time, so none is cut short but the ones
    # given their size above (and adaptiveStepRecoverySteps, set huge in _build, never makes
    # the solver lengthen one)
    it.startTime = it.currentTime = p.t
    it.endTime = t_origin + (p._n + n_samples * m + 1) * hi
    left += 1                       # the solver calls the function once before the first step
    mbs.SetPostStepUserFunction(post_step)
    try:
        p._solver.SolveSteps(mbs, p._ss)
    finally:
        mbs.SetPostStepUserFunction(0)
    if error is not None:
        raise error
    return k


def _state_within_bounds(ql: list, vl: list, i: int, rate_max: float) -> bool:
    """Every |coordinate| <= MAX_COORDINATE, every |rate| <= MAX_RATE, the arm's three rates
    <= rate_max, nothing NaN or inf (whose sum would not be finite); plain floats (a numpy
    reduction per check cost a sixth of the whole throw)."""
    va = vl[i:i + 3]
    return (math.isfinite(sum(vl) + sum(ql)) and max(va) <= rate_max and min(va) >= -rate_max
            and max(vl) <= MAX_RATE and min(vl) >= -MAX_RATE
            and max(ql) <= MAX_COORDINATE and min(ql) >= -MAX_COORDINATE)

