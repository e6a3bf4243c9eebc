"""Design maps (cosim.maps, paper Sec. 3 Figs. 4-7) and the `cosim plan` subcommand."""
from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from scipy import ndimage

from cosim import trajectory as P
from cosim.cli import main
from cosim.maps import STATUS_TORQUE, WEIGHTS, compute_maps, scenario_report


@pytest.fixture(scope="module")
def maps():
    return {tt: compute_maps(t_t=tt, t_c=0.05) for tt in (0.7, 0.8)}  # the maps of the paper's Figs. 4-7


def _tangent_angle_deg(p, v):
    """Angle between the hand velocity v and the tangent of the hand radius p (normal to p)."""
    return math.degrees(math.asin(abs(np.dot(v, p)) / np.linalg.norm(v) / np.linalg.norm(p)))


@pytest.mark.parametrize("t_t", [0.7, 0.8])
def test_minimum_max_joint_speed_is_a_straight_arm_throwing_tangentially(maps, t_t):
    """Paper Sec. 3: at the minimum of max(|w1|, |w2|) the arm is straight and the throw
    tangential.  The minimum lies on the reach boundary (the straight arm itself is singular), so
    on the 200 x 200 grid (6 mm) the elbow angle |theta2 - theta1| < 0.15 rad, and on a 0.2 mm grid
    around it < 0.05 rad with |p_r| within 1 mm of l1 + l2; the hand velocity is within 0.1 deg of
    the tangent in both."""
    m = maps[t_t]
    iy, ix = m.argmin_w_max()
    th, v = m.batch.theta_r[iy, ix], m.batch.v_r[iy, ix]
    p = np.array([m.x[ix], m.y[iy]])
    assert abs(th[1] - th[0]) < 0.15
    assert _tangent_angle_deg(p, v) < 0.1
    X, Y = np.meshgrid(np.linspace(p[0] - 0.03, p[0] + 0.03, 301), np.linspace(p[1] - 0.03, p[1] + 0.03, 301))
    b = P.solve(X, Y, t_t=t_t, t_c=m.config.t_c)
    w = np.where(b.status == P.STATUS_OK, b.w_max, np.nan)
    i = np.unravel_index(np.nanargmin(w), w.shape)
    pf = np.array([X[i], Y[i]])
    assert abs(b.theta_r[i][1] - b.theta_r[i][0]) < 0.05
    assert 0.608 - np.hypot(*pf) < 1e-3
    assert _tangent_angle_deg(pf, b.v_r[i]) < 0.1
    assert w[i] <= m.w_max[iy, ix] + 1e-12


@pytest.mark.parametrize("t_t", [0.7, 0.8])
def test_more_weight_on_target_error_moves_the_choice_inside_and_towards_the_mark(maps, t_t):
    """Fig. 7 observation, over the weights 0, 0.25, 0.5, 0.75, 1: the distance from the chosen
    release point to the mark does not increase with the weight by more than 2 grid cells
    (12 mm, the grid's argmin jumps by whole cells; at t_t = 0.7 s the w = 1 point lies 7 mm
    farther than the w = 0.75 one, on the domain's top edge) and falls by > 0.15 m from w = 0 to
    w = 1; the w = 0 point (min joint speed) sits on the domain's edge (within 2 grid cells) while
    the w = 0.5 and 0.75 points lie >= 4 cm inside the throwable domain.  (At w = 1 the pure
    target error is smallest on the domain's top edge again, near the reach circle.)"""
    m = maps[t_t]
    pts = [m.choose(w) for w in WEIGHTS]
    cell = m.x[1] - m.x[0]
    d_mark = [math.hypot(x - m.config.x_e, y - m.config.y_e) for x, y, _ in pts]
    assert all(b <= a + 2 * cell for a, b in zip(d_mark, d_mark[1:])), d_mark
    assert d_mark[0] - d_mark[-1] > 0.15, d_mark
    edge = ndimage.distance_transform_edt(m.batch.status == P.STATUS_OK) * cell
    d_edge = [edge[np.argmin(abs(m.y - y)), np.argmin(abs(m.x - x))] for x, y, _ in pts]
    assert d_edge[0] <= 2 * cell
    assert d_edge[2] >= 0.04 and d_edge[3] >= 0.04, d_edge
    for x, y, _ in pts:   # every choice is feasible: a plan within the torque limits exists
        p = P.plan_throw(x, y, t_t=t_t, t_c=m.config.t_c)
        assert p.t_r > 0


def test_criterion_normalisation_is_min_max_over_the_feasible_domain(maps):
    """J(w = 0) is the normalised max joint speed, 0 at its feasible minimum and 1 at its maximum;
    J(w = 1) is the mean of the two normalised errors, in [0, 1]."""
    m = maps[0.7]
    J0, J1 = m.criterion(0.0), m.criterion(1.0)
    assert np.nanmin(J0) == pytest.approx(0, abs=1e-12) and np.nanmax(J0) == pytest.approx(1, abs=1e-12)
    assert np.nanmin(J1) >= -1e-12 and np.nanmax(J1) <= 1 + 1e-12
    assert np.all(np.isnan(J0[~m.feasible]))
    with pytest.raises(ValueError, match="weight"):
        m.criterion(1.5)


def test_sensitivity_maps_match_the_ballistics(maps):
    """A vertical shift of the release point moves the hit by the same amount, so the Fig. 6a error
    is >= 0.05 m everywhere, and exactly 0.05 m (1e-12) somewhere in the throwable domain (where
    the horizontal shifts matter less); for a uniform speed change by s the error is
    g t_f^2 / 2 (1/s^2 - 1), so the Fig. 6b error is at least that for s = 0.9 (to 1e-12 m); one
    point checked against the 16 + 8 shifted parabolas by brute force (1e-12 m)."""
    m = maps[0.8]
    f = m.feasible
    throwable = m.batch.status == P.STATUS_OK
    assert np.nanmin(m.e_pos[throwable]) == pytest.approx(0.05, abs=1e-12)
    assert np.all(m.e_pos[throwable] >= 0.05 - 1e-12)
    tf = m.batch.t_f[f]
    assert np.all(m.e_vel[f] >= 9.81 * tf**2 / 2 * (1 / 0.81 - 1) - 1e-12)
    # one point by brute force: the hit of the shifted parabolas
    iy, ix = np.argwhere(f)[len(np.argwhere(f)) // 2]
    b = m.batch
    x, y, (vx, vy) = b.x_r[iy, ix], b.y_r[iy, ix], b.v_r[iy, ix]

    def err(x, y, vx, vy):
        t = (-2.0 - x) / vx
        return abs(0.5 - (y + vy * t - 4.905 * t * t))
    ep = max(err(x + 0.05 * math.cos(a), y + 0.05 * math.sin(a), vx, vy)
             for a in np.arange(16) * math.pi / 8)
    ev = max(err(x, y, sx * vx, sy * vy) for sx in (0.9, 1, 1.1) for sy in (0.9, 1, 1.1)
             if (sx, sy) != (1, 1))
    assert m.e_pos[iy, ix] == pytest.approx(ep, abs=1e-12)
    assert m.e_vel[iy, ix] == pytest.approx(ev, abs=1e-12)


def test_domain_tells_the_failure_kinds_apart(maps):
    """Fig. 4 at t_t = 0.7 s: unreachable, no real solution, contradicts timing, torque above the
    limit and throwable all occur; the paper point [0.265, 0.54] is throwable for t_c = 0.05 s."""
    m = maps[0.7]
    kinds = set(np.unique(m.status))
    assert {P.STATUS_OK, P.STATUS_UNREACHABLE, P.STATUS_NO_SOLUTION, P.STATUS_CONTRADICTS_TIMING,
            STATUS_TORQUE} <= kinds
    iy, ix = np.argmin(abs(m.y - 0.54)), np.argmin(abs(m.x - 0.265))
    assert m.status[iy, ix] == P.STATUS_OK


# --- cosim plan ------------------------------------------------------------------------------

def test_cosim_plan_writes_figures_and_a_usable_toml(tmp_path, capsys):
    """`cosim plan --snap 0.006 --write-toml`: five figures; the TOML's [controller] x_r, y_r, t_t,
    t_c give a plan whose t_r is a whole number of 6 ms samples (1e-9 s) and equals the printed one."""
    out, toml = tmp_path / "plan", tmp_path / "choice.toml"
    rc = main(["plan", "--t-t", "0.8", "--weight", "0.5", "--snap", "0.006", "--grid", "120",
               "--out", str(out), "--write-toml", str(toml)])
    assert rc == 0
    for name in ("fig4_domain", "fig5_max_joint_speed", "fig6a_error_position",
                 "fig6b_error_velocity", "fig7_release_points"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    written = tomllib.loads(toml.read_text())
    c, sc = written["controller"], written["scenario"]
    assert {"x_r", "y_r", "t_t", "t_c"} <= set(c)
    p = P.plan_throw(c["x_r"], c["y_r"], t_t=c["t_t"], t_c=c["t_c"], x_e=sc["mark_x_m"], y_e=sc["mark_y_m"])
    k = p.t_r / 0.006
    assert abs(k - round(k)) * 0.006 < 1e-9
    assert f"release time t_r = {p.t_r:.6f} s" in capsys.readouterr().out


@pytest.mark.parametrize("args, pattern", [
    (["--x-e", "-0.5"], r"mark x_e = -0.5 m lies within the arm's reach.*move the mark"),
    (["--t-t", "0.1", "--t-c", "0.05"], r"no release point can throw.*t_t = 0\.1 s.*increase t_t"),
    (["--x-e", "-20", "--t-c", "0.05"], r"no release point can throw to the mark \[-20\.0, 0\.5\].*mark too far"),
    (["--weight", "1.5"], r"--weight 1\.5 must lie in \[0, 1\]"),
    (["--t-c", "0"], r"t_c = 0\.0 s must satisfy 0 < t_c < t_t"),
    (["--tau-max", "1", "1"], r"torque limits.*raise the torque limits"),
])
def test_cosim_plan_infeasible_input_exits_2_with_advice(args, pattern, capsys):
    """Infeasible `cosim plan` input: exit status 2 and a message that says what to change."""
    assert main(["plan", "--no-figures", "--grid", "60", *args]) == 2
    err = capsys.readouterr().err
    assert "cosim plan: error:" in err
    import re
    assert re.search(pattern, err), err


def test_scenario_report_numbers():
    """docs/paper.md section 7: at p_r = [0.265, 0.54], t_c = 0.05 s, t_r = 0.22124 s for t_t = 0.7 s and
    0.30174 s for t_t = 0.8 s (1e-5 s); 54 samples are out of reach of t_c at t_t = 0.8 s."""
    text = scenario_report(t_c=0.05)
    assert "t_c = 0.0500 s: t_r = 0.221237 s" in text
    assert "t_c = 0.0500 s: t_r = 0.301742 s" in text
    assert "t_r = 54 samples = 0.324 s: no t_c reaches it" in text
    assert P.plan_throw(0.265, 0.54, t_t=0.7, t_c=0.05).t_r == pytest.approx(0.221237, abs=1e-5)
    assert P.plan_throw(0.265, 0.54, t_t=0.8, t_c=0.05).t_r == pytest.approx(0.301742, abs=1e-5)
