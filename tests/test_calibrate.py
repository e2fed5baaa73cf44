"""hydronet.calibrate on an analytic model whose answer is known."""

import pytest

from hydronet.calibrate import calibrate
from hydronet.errors import InputError


def _model(p):
    # figures of a two-parameter model: a line through (1, a + b) and (2, a + 2b)
    return {"y1": p["a"] + p["b"], "y2": p["a"] + 2.0 * p["b"]}


@pytest.mark.parametrize("method", ["least-squares", "nelder-mead"])
def test_recovers_known_parameters(method):
    """Targets made from a = 1.5, b = -0.5 are met and the parameters recovered to 1e-3."""
    cal = calibrate(_model, {"a": (0.0, 3.0), "b": (-2.0, 2.0)},
                    {"y1": (1.0, 0.1), "y2": (0.5, 0.1)}, max_evaluations=400,
                    method=method)
    assert abs(cal.fitted["a"] - 1.5) < 1e-3 and abs(cal.fitted["b"] + 0.5) < 1e-3
    assert max(abs(r) for r in cal.residuals.values()) < 1e-3


def test_bad_method_and_bounds_are_refused():
    with pytest.raises(InputError, match="method"):
        calibrate(_model, {"a": (0, 1)}, {"y1": (1, 1)}, method="newton")
    with pytest.raises(InputError, match="bounds"):
        calibrate(_model, {"a": (1, 0)}, {"y1": (1, 1)})
