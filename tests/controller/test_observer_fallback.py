"""No refusal for an unused part (docs/design.md section 6.3): a nominal model wrong in shape
(M22 light, the other parameters at the scenario's 0.8) that the belt observer cannot model (its
belt mode needs more than 32 RK4 substeps per sample; or its link inertia M22 - rotor2_inertia
makes the link mass matrix indefinite) refuses no controller on stepped traces: the nominal
compensator, whose control does not use the observer, throws as it would with the motor
encoders' prediction; the proposed controller falls back to the motor encoders for the throws the
observer cannot model, says so once (one warning naming the reason, trust bit 32 in every sample)
and still lands near the mark."""
import numpy as np
import pytest

from fmu_helpers import logged_throws

SHAPES = {"substeps": ({"scale": 0.8, "M22": 0.539}, "needs more than 32 RK4 substeps"),
          "link inertia": ({"scale": 0.8, "M22": 0.5}, "Parameter rotor2_inertia = 0.01")}
OBSERVER_OFF = 32


def _throws(fmu_file, shape, controller, n=1, extra=None):
    return logged_throws(fmu_file, {"nominal_model": shape}, controller, n, extra)


@pytest.mark.parametrize("shape", SHAPES)
def test_the_nominal_compensator_is_never_refused_for_the_observer(fmu_file, shape):
    model, why = SHAPES[shape]
    [(r, log)] = _throws(fmu_file, model, "nominal")
    warnings = [m for m in log if "belt observer cannot model this robot" in m]
    assert len(warnings) == 1 and why in warnings[0] and "Warning" in warnings[0]
    assert r.flight["status"] == "hit" and np.all(r.column("trust_flags").astype(int) & OBSERVER_OFF)
    # its control does not use the observer: the throw is the one with the motor encoders
    [(enc, _)] = _throws(fmu_file, model, "nominal", extra={"link_state_source": 0})
    assert np.array_equal(r.column("tau1"), enc.column("tau1"))
    assert np.array_equal(r.column("tau2"), enc.column("tau2"))
    assert r.target_error == enc.target_error


@pytest.mark.parametrize("shape", SHAPES)
def test_the_proposed_controller_falls_back_with_one_warning(fmu_file, shape):
    """Four carried throws, none refused, each hits within 3 cm (measured 0.1-1.3 cm). The first
    (from the nominal model) logs the fallback once, not once per sample, the observer off in every
    sample (trust bit 32), its prediction the motor encoders' (release and landing those of the
    throw with link_state_source = 0); the later ones start from learnt estimates the observer
    can model, and use it again without a warning."""
    model, why = SHAPES[shape]
    rows = _throws(fmu_file, model, "proposed", n=4)
    for i, (r, log) in enumerate(rows):
        fallbacks = [m for m in log if "belt observer cannot model this robot" in m]
        assert len(fallbacks) == (1 if i == 0 else 0), i
        assert not any("belt observer stops" in m for m in log)
        off = r.column("trust_flags").astype(int) & OBSERVER_OFF
        assert np.all(off) if i == 0 else not np.any(off)
        assert r.flight["status"] == "hit" and abs(r.target_error) < 0.03
    assert why in [m for m in rows[0][1] if "cannot model" in m][0]
    [(enc, _)] = _throws(fmu_file, model, "proposed", extra={"link_state_source": 0})
    first = rows[0][0]
    assert first.target_error == enc.target_error and first.release_time == enc.release_time
