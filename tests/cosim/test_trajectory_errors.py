"""Infeasible planner inputs raise ValueError saying what failed and what to change."""
from __future__ import annotations

import numpy as np
import pytest

from cosim import trajectory as P


@pytest.mark.parametrize("kw, pattern", [
    (dict(x_r=0.7, y_r=0.3, t_c=0.02), r"unreachable.*\|p_r\| = 0\.76.*l1 \+ l2 = 0\.608.*move x_r, y_r"),
    (dict(x_r=0.0, y_r=0.0, t_c=0.02), r"unreachable"),
    (dict(x_r=0.265, y_r=0.54, t_c=0.0), r"t_c = 0.* 0 < t_c < t_t"),
    (dict(x_r=0.265, y_r=0.54, t_c=0.9), r"t_c = 0\.9.*0 < t_c < t_t = 0\.8"),
    (dict(x_r=0.265, y_r=0.54, t_c=0.02, t_t=-1.0), r"t_t = -1.*positive"),
    (dict(x_r=0.265, y_r=0.54, t_c=0.02, l1=0.0), r"link lengths"),
    (dict(x_r=0.265, y_r=0.54, t_c=0.02, T_dec=-0.1), r"T_dec"),
    (dict(x_r=0.265, y_r=0.54, t_c=0.02, x_e=0.265), r"x_r = 0\.265 m equals x_e"),
    (dict(x_r=0.265, y_r=0.54, t_c=float("nan")), r"t_c = nan is not a finite number"),
])
def test_bad_parameters_name_the_parameter_and_the_range(kw, pattern):
    """Out-of-range parameters: ValueError naming the parameter, its value and the allowed range."""
    with pytest.raises(ValueError, match=pattern):
        P.plan_throw(**kw)


def test_contradicting_timing_says_what_to_change():
    """Paper point, t_t = 0.7 s, t_c = 0.01 s: the only solutions of Eq. 18 with t_f > 0 have a joint
    moving away from its release angle, so 'contradicts the timing' with advice (t_c, t_t)."""
    with pytest.raises(ValueError, match=r"contradicts the timing.*t_t = 0\.7 s, t_c = 0\.01 s.*change t_t"):
        P.plan_throw(0.265, 0.54, t_t=0.7, t_c=0.01)
    assert int(P.solve(0.265, 0.54, t_t=0.7, t_c=0.01).status) == P.STATUS_CONTRADICTS_TIMING


def test_no_real_solution_says_what_to_change():
    """A release point far from the mark on the other side with a short t_t: no real t_f > 0 of
    Eq. 18 at all; the message names t_t and suggests `cosim plan`."""
    x, y = np.meshgrid(np.linspace(-0.6, 0.6, 121), np.linspace(0.01, 0.6, 60))
    b = P.solve(x, y, t_t=0.5, t_c=0.02)
    idx = np.argwhere(b.status == P.STATUS_NO_SOLUTION)
    assert len(idx) > 0
    i, j = idx[len(idx) // 2]
    with pytest.raises(ValueError, match=r"no real solution with 0 < t_f for t_t = 0\.5 s.*change t_t"):
        P.plan_throw(x[i, j], y[i, j], t_t=0.5, t_c=0.02)


def test_status_codes_of_the_batch_planner():
    """Unreachable points (|p_r| > l1 + l2) get STATUS_UNREACHABLE and NaN results; a feasible point
    STATUS_OK with finite results."""
    b = P.solve(np.array([0.265, 0.7]), np.array([0.54, 0.3]), t_c=0.02)
    assert list(b.status) == [P.STATUS_OK, P.STATUS_UNREACHABLE]
    assert np.isfinite(b.t_r[0]) and np.isnan(b.t_r[1]) and b.n_solutions[1] == 0
