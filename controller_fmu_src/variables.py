"""The controller FMU's variables: the one table from which the build generates the C value
references and accessors (variables.h, variables.c), both model descriptions and the README's
variable tables (codegen.py does the writing; build_fmu.py runs it).

Standard library only, so that building the FMU needs nothing but Python and a C compiler.

A row is a `Var`: name, type (Real, Integer, Boolean), causality (parameter, input, output,
calculatedParameter), variability, unit, start, min, max, `min_exclusive` (the setter refuses
min itself: "> 0", which XML cannot state), the field of ModelData it reads and writes (a C
lvalue such as `gains.KD[1]`) and the description. The value reference of a row is its position
in ROWS (1, 2, ...; 0 is FMI 3's `time`), so rows are only ever appended: the value references
of existing variables never change. The model descriptions and the README list the variables
grouped by causality, in table order within each group.

Every start value is written here: the FMU's defaults are the paper scenario's (Sec. 5 of the
paper, docs/paper.md), and the build reads nothing outside controller_fmu_src. The master's
scenario file, cosim/data/paper.toml, states the same facts for the master and the plant
([scenario], [controller]); tests/controller/test_c_defaults.py checks that its values are these start
values.
"""
from __future__ import annotations

from dataclasses import dataclass

TYPES = ("Real", "Integer", "Boolean")
# every unit a row may use, with its SI base units (the <UnitDefinitions> of the descriptions)
UNITS = {"s": {"s": 1}, "m": {"m": 1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
         "rad/s2": {"rad": 1, "s": -2}, "1/s": {"s": -1}, "m/s2": {"m": 1, "s": -2},
         "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
         "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
         "kg.m2": {"kg": 1, "m": 2}, "s4/rad2": {"s": 4, "rad": -2}, "1/(N.m)": {"kg": -1, "m": -2, "s": 2},
         "s2/rad2": {"s": 2, "rad": -2}, "rad2/s4": {"rad": 2, "s": -4}, "1": {}}
CAUSALITIES = ("parameter", "input", "output", "calculatedParameter")


@dataclass(frozen=True)
class Var:
    name: str
    type: str                  # Real | Integer | Boolean
    causality: str             # parameter | input | output | calculatedParameter
    variability: str           # fixed | continuous | discrete
    unit: str                  # "" when dimensionless or not a Real
    start: float | int | None
    min: float | int | None
    max: float | int | None
    min_exclusive: bool        # True: the value must be > min (the setter refuses min itself)
    field: str                 # C lvalue in ModelData
    description: str


def par(name, type_, unit, start, field, description, *, min=None, max=None, gt=False) -> Var:
    """A parameter (fixed: set before exitInitializationMode)."""
    return Var(name, type_, "parameter", "fixed", unit, start, min, max, gt, field, description)


def inp(name, unit, field, description, *, type_="Real", min=None, max=None) -> Var:
    """An input (a Real is continuous, starting at 0; a Boolean discrete, starting false)."""
    if type_ == "Boolean":
        return Var(name, type_, "input", "discrete", unit, False, None, None, False, field, description)
    return Var(name, type_, "input", "continuous", unit, 0.0, min, max, False, field, description)


def out(name, type_, unit, field, description) -> Var:
    return Var(name, type_, "output", "discrete", unit, None, None, None, False, field, description)


def calc(name, type_, unit, field, description) -> Var:
    """A calculated parameter: the plan, computed at exitInitializationMode."""
    return Var(name, type_, "calculatedParameter", "fixed", unit, None, None, None, False, field,
               description)


R, I, B = TYPES
EST = (("M12", "M12 in phi1 (coupling inertia)", "kg.m2"), ("M11", "M11 (joint 1 inertia)", "kg.m2"),
       ("Mg1", "Mg1 (joint 1 gravity torque amplitude)", "N.m"),
       ("D1", "D1 (joint 1 viscous friction)", "N.m.s/rad"), ("F1", "F1 (joint 1 Coulomb friction)", "N.m"),
       ("M12", "M12 in phi2 (coupling inertia)", "kg.m2"), ("M22", "M22 (joint 2 inertia)", "kg.m2"),
       ("Mg2", "Mg2 (joint 2 gravity torque amplitude)", "N.m"),
       ("D2", "D2 (joint 2 viscous friction, on theta2'-theta1')", "N.m.s/rad"),
       ("F2", "F2 (joint 2 Coulomb friction, on theta2'-theta1')", "N.m"))
# The paper scenario's nominal model: 0.8 x plant.rigid_parameters(PlantConfig()) (a model 20 %
# light in every parameter), rounded to 15 digits; tests/controller/test_fmu_variables.py checks the product.
PHI0 = (0.043250688, 0.107316394666667, 3.60254592, 0.04, 0.08,
        0.043250688, 0.040776874666667, 1.39568832, 0.04, 0.08)
GAMMA_UNIT = {"M12": "s4/rad2", "M11": "s4/rad2", "M22": "s4/rad2", "Mg1": "1/(N.m)", "Mg2": "1/(N.m)",
              "D1": "s2/rad2", "D2": "s2/rad2", "F1": "1/(N.m)", "F2": "1/(N.m)"}
GAMMA0 = (1e-4, 1e-4, 1e-2, 1e-3, 1e-3)


def _phi_name(i: int) -> str:
    return f"phi{i // 5 + 1}_{EST[i][0]}"


def _estimate_rows(kind: str) -> list[Var]:
    rows = []
    for i, (_, what, unit) in enumerate(EST):
        j, m = divmod(i, 5)
        if kind == "initial":
            rows.append(par(f"{_phi_name(i)}_0", R, unit, PHI0[i], f"phi0[{j}][{m}]",
                            f"Initial estimate of {what}; nominal value in mode 0"))
        elif kind == "nominal":
            rows.append(par(f"{_phi_name(i)}_nom", R, unit, 0.0, f"phi_nom_param[{j}][{m}]",
                            f"Nominal value of {what} for the robust law: anchor of its bounds, target "
                            f"of the leakage, start of the fallback; 0 = {_phi_name(i)}_0"))
        elif kind == "gain":
            est = EST[i][0]
            rows.append(par(f"gamma{j + 1}_{est}", R, GAMMA_UNIT[est], GAMMA0[m], f"gains.gamma[{j}][{m}]",
                            f"Adaptation gain Gamma of estimate {_phi_name(i)} (Eq. 14, per sample)",
                            min=0.0, gt=True))
        else:
            rows.append(out(_phi_name(i), R, unit, f"phi[{j}][{m}]", f"Current estimate of {what}"))
    return rows


ROWS: list[Var] = [
    # value references 1 .. 45: parameters. Sample period, arm, mark, start pose, release point
    # and timing are the paper scenario's (Sec. 5; cosim/data/paper.toml repeats them)
    par("mode", I, "", 2, "mode", "Controller: 0 nominal compensator (Eq. 3+5), 1 adaptive (Eq. 11-14), "
        "2 adaptive + release-time modification (Sec. 4)", min=0, max=2),
    par("Ts", R, "s", 0.006, "Ts", "Sample period of the controller", min=0.0, gt=True),
    par("l1", R, "m", 0.304, "l1", "Length of link 1", min=0.0, gt=True),
    par("l2", R, "m", 0.304, "l2", "Length of link 2", min=0.0, gt=True),
    par("g", R, "m/s2", 9.81, "g", "Gravitational acceleration (along -y)", min=0.0),
    par("x_e", R, "m", -2.0, "x_e", "Mark position x"),
    par("y_e", R, "m", 0.5, "y_e", "Mark position y"),
    par("t_t", R, "s", 0.8, "t_t", "Total task time t_t = t_r + t_f (Eq. 18)", min=0.0, max=5.0, gt=True),
    par("t_c", R, "s", 0.025, "t_c", "Half length of the release stage, t_c = t_r - t_S1 (Eq. 18)",
        min=0.0, max=5.0, gt=True),
    par("T_dec", R, "s", 0.0, "T_dec", "Deceleration stage duration for both joints; "
        "0 = mirror of each acceleration stage", min=0.0, max=60.0),
    par("theta1_0", R, "rad", 0.0, "theta0[0]", "Initial angle of joint 1 (absolute)"),
    par("theta2_0", R, "rad", 0.0, "theta0[1]", "Initial angle of joint 2 (absolute)"),
    par("x_r", R, "m", 0.265, "x_r", "Planned release position x"),
    par("y_r", R, "m", 0.54, "y_r", "Planned release position y"),
    *_estimate_rows("initial"),
    par("Lambda1", R, "1/s", 20.0, "gains.Lambda[0]", "Lambda_1 of Eq. 5/12", min=0.0, gt=True),
    par("Lambda2", R, "1/s", 20.0, "gains.Lambda[1]", "Lambda_2 of Eq. 5/12", min=0.0, gt=True),
    par("KD1", R, "N.m.s/rad", 2.0, "gains.KD[0]", "PD gain K_D1 of Eq. 5/12", min=0.0, gt=True),
    par("KD2", R, "N.m.s/rad", 1.0, "gains.KD[1]", "PD gain K_D2 of Eq. 5/12", min=0.0, gt=True),
    *_estimate_rows("gain"),
    par("lambda_pen1", R, "rad2/s4", 1000.0, "gains.lambda_pen[0]", "Penalty weight lambda_1 of Eq. 14 "
        "(stable for 0 < (gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 < 2)", min=0.0),
    par("lambda_pen2", R, "rad2/s4", 1000.0, "gains.lambda_pen[1]", "Penalty weight lambda_2 of Eq. 14",
        min=0.0),
    par("tau_max1", R, "N.m", 40.0, "gains.tau_max[0]", "Torque limit of joint 1 (output saturation)",
        min=0.0, gt=True),
    par("tau_max2", R, "N.m", 20.0, "gains.tau_max[1]", "Torque limit of joint 2 (output saturation)",
        min=0.0, gt=True),
    par("n_est_stop", I, "", 5, "n_est_stop",
        "Estimation runs for samples k < k_r_plan - n_est_stop, frozen after", min=0),
    par("n_mod_before", I, "", 4, "n_mod_before",
        "Release-time modification window starts at k_r_plan - n_mod_before (mode 2)", min=0, max=500),
    par("n_mod_after", I, "", 4, "n_mod_after",
        "Release-time modification window ends at k_r_plan + n_mod_after (mode 2)", min=0, max=500),
    # 46 .. 49: inputs
    inp("theta1_m", "rad", "q_m[0]", "Measured motor angle 1 (= theta1)"),
    inp("theta2_m", "rad", "q_m[1]", "Measured motor angle 2 (= theta2 through the belt)"),
    inp("omega1_m", "rad/s", "omega_m[0]", "Measured motor rate 1"),
    inp("omega2_m", "rad/s", "omega_m[1]", "Measured motor rate 2"),
    # 50 .. 81: outputs
    out("tau1", R, "N.m", "ctl.tau[0]", "Joint 1 torque after saturation, held over [t_k, t_k+1)"),
    out("tau2", R, "N.m", "ctl.tau[1]", "Joint 2 torque after saturation, held over [t_k, t_k+1)"),
    out("release", B, "", "released",
        "Release command: false until the release sample, true from then on (rises exactly once)"),
    out("qd1", R, "rad", "qd[0]", "Reference angle of joint 1 at t_k"),
    out("qd2", R, "rad", "qd[1]", "Reference angle of joint 2 at t_k"),
    out("qd1_dot", R, "rad/s", "qd_dot[0]", "Reference rate of joint 1 at t_k"),
    out("qd2_dot", R, "rad/s", "qd_dot[1]", "Reference rate of joint 2 at t_k"),
    out("qd1_ddot", R, "rad/s2", "qd_ddot[0]", "Reference acceleration of joint 1 at t_k"),
    out("qd2_ddot", R, "rad/s2", "qd_ddot[1]", "Reference acceleration of joint 2 at t_k"),
    out("e1", R, "rad", "ctl.e[0]", "Angle error e1 = qd1 - theta1_m"),
    out("e2", R, "rad", "ctl.e[1]", "Angle error e2 = qd2 - theta2_m"),
    out("e1_dot", R, "rad/s", "ctl.e_dot[0]", "Rate error qd1_dot - omega1_m"),
    out("e2_dot", R, "rad/s", "ctl.e_dot[1]", "Rate error qd2_dot - omega2_m"),
    out("tau_f1", R, "N.m", "ctl.tau_f[0]", "PD part tau_f1 = KD1 (e1_dot + Lambda1 e1) (Eq. 12)"),
    out("tau_f2", R, "N.m", "ctl.tau_f[1]", "PD part tau_f2 = KD2 (e2_dot + Lambda2 e2) (Eq. 12)"),
    *_estimate_rows("current"),
    out("e_y_pred", R, "m", "e_y_pred", "Predicted target error of the chosen release candidate "
        "(Eq. 21); frozen at release; 0 before the first prediction"),
    out("t_R", R, "s", "t_R", "Current release time (startTime + n Ts of the chosen candidate; "
        "the planned sample before the window)"),
    out("stage", I, "", "stage", "Reference stage: 0 rest before any joint starts, 1 acceleration "
        "(until t_S1), 2 release stage (t_S1 .. t_S2), 3 deceleration (until the last joint stops), "
        "4 hold"),
    out("saturated", B, "", "saturated", "A torque was saturated at this sample"),
    out("sat_count", I, "", "sat_count", "Number of samples with saturation since start of the throw"),
    out("estimating", B, "", "estimating", "Estimates were updated at this sample (Eq. 14)"),
    out("t_release", R, "s", "t_release", "Time of the release edge; -1 before"),
    # 82 .. 95: calculated parameters (the plan)
    calc("t_r_plan", R, "s", "plan.t_r", "Planned release time t_r = t_t - t_f (relative to startTime)"),
    calc("t_f_plan", R, "s", "plan.t_f", "Planned flight time t_f (Eq. 18)"),
    calc("theta1_r", R, "rad", "plan.theta_r[0]",
         "Release angle of joint 1 (inverse kinematics, theta1 >= theta2)"),
    calc("theta2_r", R, "rad", "plan.theta_r[1]", "Release angle of joint 2"),
    calc("omega1_r", R, "rad/s", "plan.w[0]", "Release rate of joint 1 (Eq. 17 + inverse Jacobian)"),
    calc("omega2_r", R, "rad/s", "plan.w[1]", "Release rate of joint 2"),
    calc("t_S1", R, "s", "plan.t_S1", "End of the acceleration stage (both joints)"),
    calc("t_S2", R, "s", "plan.t_S2", "End of the release stage t_r + t_c"),
    calc("t_start1", R, "s", "plan.t_start[0]", "Start of motion of joint 1"),
    calc("t_start2", R, "s", "plan.t_start[1]", "Start of motion of joint 2"),
    calc("k_r_plan", I, "", "k_r", "Planned release sample round(t_r_plan / Ts)"),
    calc("n_solutions", I, "", "plan.n_solutions",
         "Number of valid solutions t_f of Eq. 18 (the one with smallest max joint speed is used)"),
    calc("tau_plan_max1", R, "N.m", "tau_plan_max[0]",
         "Max |tau1| of the planned trajectory with the initial estimates (Eq. 3)"),
    calc("tau_plan_max2", R, "N.m", "tau_plan_max[1]",
         "Max |tau2| of the planned trajectory with the initial estimates (Eq. 3)"),
    # appended after the first release (value references are never reused or moved)
    par("release_latency", R, "s", 0.002, "release_latency", "Latency of the hand: the object leaves "
        "this long after the release command; every prediction, in every mode, takes the hand state "
        "then (0: the paper's predictor, Eq. 20-21)", min=0.0, max=0.05),
    # the paper scenario's release on the grid: t_t moved so that t_r is the paper's 54 Ts
    par("release_on_grid", I, "", 2, "release_on_grid", "Release on the sample grid: 0 plan with t_t "
        "and t_c as given (a warning when t_r is not a multiple of Ts), 1 move t_c, 2 move t_t so that "
        "t_r lands on the sample of t_r_target", min=0, max=2),
    par("t_r_target", R, "s", 0.324, "t_r_target", "Release time to land on with release_on_grid 1 or 2, "
        "rounded to the nearest sample; 0: the sample nearest the plan with the given t_t and t_c (or "
        "the next one on the other side if none reaches it)", min=0.0, max=5.0),
    calc("t_t_plan", R, "s", "t_t_plan", "Total task time the plan used (t_t, moved with release_on_grid = 2)"),
    calc("t_c_plan", R, "s", "t_c_plan",
         "Half length of the release stage the plan used (t_c, moved with release_on_grid = 1)"),
    # the release between samples and the belt observer (docs/design.md section 6)
    par("release_subsample", I, "", 1, "release_subsample", "1: the release command is an instant "
        "between samples, release_delay after the sample at which release rises (mode 2: chosen in "
        "the window; modes 0, 1: the planned t_r itself); 0: at samples only (the paper)",
        min=0, max=1),
    par("link_state_source", I, "", 1, "link_state_source", "Link state of the predictions: 0 the "
        "motor encoders (the paper), 1 the belt observer (motor encoders, torques, belt model), 2 the "
        "belt observer that also reads the link-side encoder theta2_l", min=0, max=2),
    par("belt_stiffness", R, "N.m/rad", 400.0, "belt_stiffness", "Belt model of the observer: "
        "torsional stiffness between motor 2 and link 2", min=0.0, max=1e6, gt=True),
    par("belt_damping", R, "N.m.s/rad", 0.1, "belt_damping", "Belt model of the observer: damping "
        "on the twist rate", min=0.0, max=1e3),
    par("rotor2_inertia", R, "kg.m2", 0.01, "rotor2_inertia", "Belt model of the observer: inertia "
        "of the rotor of motor 2 behind the belt (a part of M22; below phi2_M22_0)", min=0.0,
        max=10.0, gt=True),
    inp("theta2_l", "rad", "theta2_l", "Link-side encoder angle of link 2 (absolute theta2), read "
        "with link_state_source = 2"),
    out("release_delay", R, "s", "release_delay", "The hand is commanded open this long after the "
        "sample at which release rose (t_release), 0 <= release_delay < Ts; 0 before release"),
    out("theta1_obs", R, "rad", "q_obs[0]", "Link angle 1 the predictions use (the observer's, or "
        "the motor encoder's); frozen at release"),
    out("theta2_obs", R, "rad", "q_obs[1]", "Link angle 2 the predictions use; frozen at release"),
    out("omega1_obs", R, "rad/s", "omega_obs[0]", "Link rate 1 the predictions use; frozen at release"),
    out("omega2_obs", R, "rad/s", "omega_obs[1]", "Link rate 2 the predictions use; frozen at release"),
    # the robust adaptation (docs/design.md section 7); adapt_robust = false is the paper's law
    par("adapt_robust", B, "", True, "adapt_robust", "Robust adaptation: true applies the adapt_* "
        "parameters and release_rate_filter; false is the paper's law exactly (Eq. 11-14, the "
        "predictor on the measured rates), every adapt_* parameter ignored"),
    par("adapt_regressor", I, "", 1, "adapt_regressor", "Regressor of the robust law: 0 at the measured "
        "q, q' with qr'' = qd'' + Lambda e' (Eq. 11-13), 1 at the reference qd, qd', qd'' (the estimates "
        "only feed forward; the feedback is the nominal compensator's)", min=0, max=1),
    par("adapt_projection", B, "", True, "adapt_projection", "Keep every estimate within its bounds "
        "(adapt_bound_lo, adapt_bound_hi times its nominal value) and the estimated inertia matrix "
        "positive definite with the margin adapt_M_margin"),
    par("adapt_bound_lo", R, "1", 0.25, "adapt_bound_lo", "Lower bound of the M12, Mjj, Mgj estimates "
        "as a fraction of their nominal value (friction estimates: 0)", min=0.0, max=1.0),
    par("adapt_bound_hi", R, "1", 4.0, "adapt_bound_hi", "Upper bound of every estimate as a multiple "
        "of its nominal value", min=1.0, max=1e6),
    par("adapt_M_margin", R, "1", 0.1, "adapt_M_margin", "Projection keeps each M12 estimate within "
        "M12^2 <= (1 - adapt_M_margin) M11 M22", min=0.0, max=0.99),
    *_estimate_rows("nominal"),
    par("adapt_skip_saturated", B, "", True, "adapt_skip_saturated", "No estimate update in a sample "
        "whose torque saturates (the sample keeps the previous estimates, also for its torque)"),
    par("adapt_nu", R, "1", 16.0, "adapt_nu", "Normalised step: the update is divided by "
        "1 + adapt_nu 2 zeta' Gamma zeta, so the model torque moves by less than |tau_f| / adapt_nu per "
        "sample; 0 = the paper's step", min=0.0, max=1e6),
    par("adapt_dead_zone", R, "rad/s", 0.1, "adapt_dead_zone", "Dead zone of the update: "
        "s = e' + Lambda e (low-passed) is shrunk by this, no update while |s| is below it", min=0.0,
        max=1e3),
    par("adapt_s_filter", R, "s", 0.02, "adapt_s_filter", "Time constant of the first-order low-pass "
        "of s = e' + Lambda e that drives the update; 0 = none", min=0.0, max=1.0),
    par("adapt_leakage", R, "1", 0.0, "adapt_leakage", "Leakage per sample: the estimates move by "
        "-adapt_leakage (phi - phi_nom) towards the nominal ones; 0 = none", min=0.0, max=0.5),
    par("release_rate_filter", R, "s", 0.01, "release_rate_filter", "Time constant of the first-order "
        "low-pass of the measured rates the release predictor extrapolates from (mode 2, with "
        "adapt_robust); 0 = the measured rates", min=0.0, max=1.0),
    par("adapt_init_fallback", B, "", True, "adapt_init_fallback", "When the plan needs more than "
        "tau_max with the (projected) initial estimates, start the throw from the nominal ones (one "
        "warning) instead of refusing it"),
    out("adapt_skipped", I, "", "adapt_skipped", "Samples of this throw whose estimate update was "
        "discarded because the torque saturated (adapt_skip_saturated)"),
    calc("init_estimates", I, "", "init_estimates", "Estimates the throw started from: 0 the initial "
         "ones as given, 1 those projected onto the bounds, 2 the nominal ones (the plan needed more "
         "than tau_max)"),
    # a master that steps all FMUs in parallel (docs/design.md section 9); 0 is the paper's
    par("output_delay", I, "", 0, "output_delay", "Samples between the controller's output and its "
        "effect: 0 the master applies the outputs of sample k over [t_k, t_k+1) (Gauss-Seidel, the "
        "paper); 1 one sample later, as a master that steps all FMUs in parallel does (Jacobi: "
        "libcosim, Ecos, fmpy's SSP import): the outputs of sample k are then the law of sample k+1 "
        "computed from the state predicted for t_k+1 (belt observer, torque in flight)",
        min=0, max=1),
    # the robust law and the belt observer together (docs/design.md sections 6.3 and 7.4)
    par("observer_model", I, "", 0, "observer_model", "Rigid model of the belt observer: 0 the current "
        "estimates, 1 the estimates the throw starts from (held over the throw), 2 the nominal model "
        "(phi*_nom, 0 entries phi*_0)", min=0, max=2),
    par("release_error_dynamics", I, "", 1, "release_error_dynamics", "Error dynamics of the release "
        "predictor: 0 Eq. 20 in every mode (the loop of the paper's law); 1 the loop of the law in use: "
        "Eq. 20 for the paper's law, e'' = -M^-1 KD (e' + Lambda e) for the nominal compensator and "
        "the robust law's reference regressor (adapt_regressor = 1)", min=0, max=1),
    out("obs_innovation", R, "1", "obs_innovation", "RMS of the belt observer's innovations over about "
        "the last 10 samples, in units of the standard deviation its design predicts (0 without the "
        "observer; frozen at the release or when it stops); smallest with the right belt_stiffness"),
    # the robust law's feedback on a belt whose mode is near half the sample rate (docs/design.md 7.2)
    par("adapt_rate_blend", R, "1", 0.25, "adapt_rate_blend", "Weight b of the previous sample's "
        "measured rates in the rates the robust law's feedback uses: (1 - b) omega_k + b omega_k-1, a "
        "two-tap filter with gain 1 at rest, 1 - 2 b at half the sample rate and a delay of b Ts; "
        "it stops the sample-to-sample torque chatter of high PD gains on a stiff belt (with "
        "adapt_robust, mode >= 1); 0 = this sample's rates (the paper's)", min=0.0, max=0.5),
    # the belt identified in the throw (docs/design.md section 6.6)
    par("belt_identify", I, "", 1, "belt_identify", "Belt identification in the throw: 1 (default) a bank "
        "of belt observers over belt_identify_points candidate stiffnesses (their gains designed once "
        "with the nominal model), the release prediction using the one whose innovations are smallest "
        "so far (modes 1 and 2, link_state_source >= 1, output_delay = 0; a warning with "
        "output_delay = 1); 0 the observer with belt_stiffness only (as before the extension; the "
        "presets nominal and paper)", min=0, max=1),
    par("belt_identify_lo", R, "N.m/rad", 40.0, "belt_identify_lo", "Softest candidate belt of the "
        "identification", min=0.0, max=1e6, gt=True),
    par("belt_identify_hi", R, "N.m/rad", 4000.0, "belt_identify_hi", "Stiffest candidate belt of the "
        "identification (candidates the observer cannot model, more than 32 RK4 substeps per sample, "
        "are left out)", min=0.0, max=1e6, gt=True),
    par("belt_identify_points", I, "", 21, "belt_identify_points", "Candidate belts of the "
        "identification, geometric from belt_identify_lo to belt_identify_hi", min=3, max=32),
    out("belt_identified", R, "N.m/rad", "belt_identified", "The belt stiffness of the observer the "
        "predictions use: the identified candidate (belt_identify = 1), else belt_stiffness; frozen at "
        "the release"),
    # the paper's own reading of its release-time modification (docs/design.md section 4.1)
    par("release_rule", I, "", 0, "release_rule", "Release rule of mode 2: 0 the candidate with the "
        "smallest predicted |e_y| over the samples from now to the window's end (between samples with "
        "release_subsample); 1 the paper's forward search: from the window's start, release at the "
        "first sample whose predicted |e_y| of releasing now is not smaller than the previous sample's "
        "(at samples only, release_subsample ignored)", min=0, max=1),
    # landing feedback and the trust in the prediction (docs/design.md section 10)
    par("landing_feedback", I, "", 1, "landing.feedback", "Landing feedback: 1 learn the bias "
        "landing_bias of the predicted target error from the measured landings (inputs target_error, "
        "hit) and aim the release at predicted + bias = 0 (e_y_pred includes it); 0 the paper's "
        "open-loop prediction (the landing_* parameters only pass through to the outputs)",
        min=0, max=1),
    par("landing_bias_0", R, "m", 0.0, "landing.bias_0", "Bias b of the predicted target error at "
        "the start of this throw: the previous throw's output landing_bias (carried like the "
        "estimates); |b| <= landing_bias_max", min=-1.0, max=1.0),
    par("landing_bias_sd_0", R, "m", 0.03, "landing.bias_sd_0", "Standard deviation of "
        "landing_bias_0 (carried: the previous throw's landing_bias_sd); the prior of a first throw",
        min=0.0, max=1.0),
    par("landing_scatter_0", R, "m", 0.006, "landing.scatter_0", "Scatter (rms) of the landings "
        "about their predictions learnt so far (carried: the previous throw's landing_scatter)",
        min=0.0, max=1.0),
    par("landing_contradicted_0", B, "", False, "landing.contradicted_0", "The previous landing "
        "contradicted its prediction (carried: the previous throw's landing_contradicted)"),
    par("landing_last_residual_0", R, "m", 0.0, "landing.last_residual_0", "Residual of the last "
        "landing learnt from (carried: the previous throw's landing_last_residual); the scatter is "
        "learnt from successive residuals", min=-1.0, max=1.0),
    par("landing_count_0", I, "", 0, "landing.count_0", "Landings learnt from so far (carried: the "
        "previous throw's landing_count); 0: none yet", min=0, max=1000000000),
    par("landing_noise_sd", R, "m", 0.005, "landing.noise_sd", "Smallest scatter of a landing about "
        "its prediction the filter assumes (its measurement noise is max(landing_noise_sd, "
        "landing_scatter_0)^2)", min=0.0, max=1.0, gt=True),
    par("landing_drift_sd", R, "m", 0.0005, "landing.drift_sd", "Random walk of the bias per throw "
        "(process noise of the filter): its gain in steady state is about landing_drift_sd / "
        "landing_noise_sd", min=0.0, max=1.0),
    par("landing_jump_sigma", R, "1", 4.0, "landing.jump_sigma", "Change detector: a residual beyond "
        "this many standard deviations contradicts the prediction, inflates the bias variance (the "
        "bias is relearnt within a few throws) and sets landing_contradicted", min=1.0, max=1000.0),
    par("landing_gain_max", R, "1", 0.3, "landing.gain_max", "Largest gain of one landing: the bias "
        "moves by at most this share of a residual (the correction converges while the landing "
        "responds to the aim with up to 2 / landing_gain_max times the model's sensitivity)",
        min=0.0, max=1.0, gt=True),
    par("landing_jump_gain", R, "1", 0.5, "landing.jump_gain", "Largest gain of the first landing "
        "(landing_count_0 = 0) and of a landing that contradicts its prediction (beyond "
        "landing_jump_sigma): a change of the robot is learnt by this share at once", min=0.0, max=1.0,
        gt=True),
    par("landing_bias_max", R, "m", 0.1, "landing.bias_max", "Bound of the learnt bias: "
        "|landing_bias| <= landing_bias_max", min=0.0, max=1.0),
    par("landing_scatter_weight", R, "1", 0.2, "landing.scatter_weight", "Weight of one landing in "
        "the learnt scatter (an exponential average over about 1 / landing_scatter_weight throws)",
        min=0.0, max=1.0, gt=True),
    par("trust_innovation_max", R, "1", 0.04, "trust_innovation_max", "obs_innovation above this "
        "sets bit 1 of trust_flags and scales e_y_pred_sd by obs_innovation / trust_innovation_max",
        min=0.0, gt=True),
    par("trust_settle_tol", R, "1", 0.02, "trust_settle_tol", "Estimates that moved by more than "
        "this in the throw (|phi_j - phi_j,start| / |phi_j,start|, the larger joint) set bit 2 of "
        "trust_flags and scale e_y_pred_sd by the ratio", min=0.0, gt=True),
    inp("target_error", "m", "landing_z", "Measured target error y_e - y_hit of this throw (a camera "
        "or a sensor at the mark; the plant FMU's target_error), read once hit is true",
        min=-100.0, max=100.0),
    inp("hit", "", "landing_hit", "The object crossed the mark's plane and target_error is valid "
        "(the plant FMU's hit): the first sample after the release with hit true learns from it",
        type_=B),
    out("landing_bias", R, "m", "landing_next.bias", "Bias of the predicted target error for the "
        "next throw (landing_bias_0 until this throw's landing is learnt; carry it to "
        "landing_bias_0)"),
    out("landing_bias_sd", R, "m", "landing_next.bias_sd", "Its standard deviation (carry it to "
        "landing_bias_sd_0)"),
    out("landing_scatter", R, "m", "landing_next.scatter", "Landing scatter learnt (carry it to "
        "landing_scatter_0)"),
    out("landing_contradicted", B, "", "landing_next.contradicted", "This throw's landing "
        "contradicted its prediction (beyond landing_jump_sigma sd; carry it to "
        "landing_contradicted_0); landing_contradicted_0 until the landing"),
    out("landing_last_residual", R, "m", "landing_next.last_residual", "Residual of the last landing "
        "learnt from (carry it to landing_last_residual_0)"),
    out("landing_count", I, "", "landing_next.count", "Landings learnt from (carry it to "
        "landing_count_0)"),
    out("landing_residual", R, "m", "landing_residual", "Measured minus predicted target error of "
        "this throw (target_error - e_y_pred); 0 until the landing is learnt"),
    out("landing_updated", B, "", "landing_updated", "This throw's landing was taken (once per "
        "throw, the first sample after the release with hit true)"),
    out("e_y_pred_sd", R, "m", "e_y_pred_sd", "How far to trust e_y_pred: its standard deviation "
        "sqrt(landing_bias_sd_0^2 + R) (R: the landing scatter), scaled up by the flags of "
        "trust_flags; frozen at release"),
    out("trust_flags", I, "", "trust_flags", "Why not to trust e_y_pred, bits: 1 observer innovation "
        "high, 2 estimates not settled, 4 torque saturated, 8 landing bias not converged, 16 the last "
        "landing contradicted its prediction, 32 observer on the nominal fallback or stopped, 64 no "
        "valid prediction at the release, 128 coarse encoders (rate_estimate = 2); frozen at "
        "release, bit 16 set by this throw's landing"),
    # the rates from coarse encoders (docs/design.md section 6.7)
    par("rate_estimate", I, "", 2, "rate_estimate", "Rates of the control law: 0 the measured rates "
        "omega1_m, omega2_m (the paper's; the presets nominal and paper); 1 estimated from the encoder "
        "angles by a per-joint steady-state Kalman filter (angle and rate, driven by the reference "
        "acceleration; rate_estimate_angle_sd, rate_estimate_accel_sd; also the predictor's with "
        "link_state_source = 0); 2 (default) the measured rates until they scatter about the filter's "
        "by more than rate_noise_max (coarse or noisy encoders), then for the rest of the throw the "
        "filter's, with the predictions from the motor encoders (trust_flags bit 128); 1 and 2 not "
        "with output_delay = 1, whose lookahead gives the rates", min=0, max=2),
    par("rate_estimate_angle_sd", R, "rad", 2e-5, "rate_estimate_angle_sd", "Standard deviation of "
        "an encoder angle reading that the rate filter assumes (quantisation and noise; 4.4e-4 rad is "
        "the quantisation of a 2^12-count encoder, 2 pi / 4096 / sqrt(12))", min=0.0, max=1.0,
        gt=True),
    par("rate_estimate_accel_sd", R, "rad/s2", 10.0, "rate_estimate_accel_sd", "Standard deviation "
        "of the joint acceleration about the reference acceleration, held over a sample, that the "
        "rate filter assumes (the paper robot: 4.4 rad/s^2 at joint 1, 15 at the rotor of joint 2)",
        min=0.0, max=1e6, gt=True),
    par("rate_noise_max", R, "rad/s", 0.2, "rate_noise_max", "rate_estimate = 2: the rms of the "
        "measured rates about the rate filter's (rate_noise; at least 8 samples of the throw) above "
        "which the encoders count as coarse (the paper robot: 0.05 rad/s; 2^14 counts 0.3, 2^12 counts "
        "1.2)", min=0.0, max=1e6, gt=True),
    par("coarse_sensing_0", B, "", False, "coarse_sensing_0", "rate_estimate = 2: an earlier throw "
        "found the encoders coarse (carried: the previous throw's coarse_sensing); the throw then uses "
        "the rate filter and the motor encoders from its first sample"),
    out("coarse_sensing", B, "", "coarse_next", "rate_estimate = 2: this throw found the encoders "
        "coarse (rate_noise above rate_noise_max; coarse_sensing_0 until 8 samples are in; carry it to "
        "coarse_sensing_0)"),
    out("rate_noise", R, "rad/s", "rate_noise", "rate_estimate = 2: rms of the measured rates about the "
        "rate filter's over the throw's samples so far, the smaller of the two joints' (frozen at release)"),
]


def value_reference(row: Var) -> int:
    return ROWS.index(row) + 1


def load() -> list[Var]:
    """The rows, each checked (a row that cannot be generated is refused here, naming it)."""
    for row in ROWS:
        check_row(row)
    names = [r.name for r in ROWS]
    if len(set(names)) != len(names):
        raise ValueError("variables.py: duplicate variable names")
    return list(ROWS)


def check_row(row: Var) -> None:
    """A row that cannot be generated is an error here, not a broken model description later."""
    if row.type not in TYPES or row.causality not in CAUSALITIES:
        raise ValueError(f"variables.py: {row.name}: type {row.type!r} or causality {row.causality!r} unknown")
    if row.type == "Integer" and row.start is not None and not isinstance(row.start, int):
        raise ValueError(f"variables.py: {row.name}: Integer start {row.start!r} is not an integer")
    if row.type == "Real" and row.start is not None and not isinstance(row.start, (int, float)):
        raise ValueError(f"variables.py: {row.name}: start {row.start!r} is not a number")
    if row.start is not None and not isinstance(row.start, bool):
        lo, hi = row.min, row.max
        if (lo is not None and (row.start < lo or (row.min_exclusive and row.start == lo))) or \
                (hi is not None and row.start > hi):
            raise ValueError(f"variables.py: {row.name}: start {row.start} outside its range")
    if row.type == "Boolean" and row.causality == "input" and row.variability != "discrete":
        raise ValueError(f"variables.py: {row.name}: a Boolean input is discrete")
    if row.type == "Boolean" and row.start is not None and not isinstance(row.start, bool):
        raise ValueError(f"variables.py: {row.name}: Boolean start {row.start!r} is not true or false")
    if row.type == "Boolean" and (row.min is not None or row.max is not None):
        raise ValueError(f"variables.py: {row.name}: a Boolean has no range")
    if row.unit and row.unit not in UNITS:
        raise ValueError(f"variables.py: {row.name}: unit {row.unit!r} is not in UNITS")
    if row.causality in ("output", "calculatedParameter") and (row.min is not None or row.max is not None):
        raise ValueError(f"variables.py: {row.name}: only parameters and inputs have a range")
