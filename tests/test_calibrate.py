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


def test_solve_meets_each_figure_to_its_tolerance():
    """solve (root finding, one figure per unknown) on the same model, one unknown on a
    log scale: a = 1.5, b = 0.5 from y1 = 2, y2 = 2.5, each to 1e-6; the model is run
    only once per point (cache)."""
    from hydronet.calibrate import solve

    calls = []

    def model(p):
        calls.append(p)
        return _model(p)

    cache: dict = {}
    sol = solve(model, {"a": (0.1, 3.0, "log"), "b": (-2.0, 2.0)},
                {"y1": (2.0, 1e-6), "y2": (2.5, 1e-6)}, cache=cache)
    assert sol.success
    assert sol.fitted["a"] == pytest.approx(1.5, abs=1e-5)
    assert sol.fitted["b"] == pytest.approx(0.5, abs=1e-5)
    assert len(calls) == sol.evaluations == len(cache)
    again = solve(model, {"a": (0.1, 3.0, "log"), "b": (-2.0, 2.0)},
                  {"y1": (2.0, 1e-6), "y2": (2.5, 1e-6)}, cache=cache)
    assert again.evaluations == 0  # every point from the cache
    unreachable = solve(model, {"a": (0.1, 0.2), "b": (-0.1, 0.1)},
                        {"y1": (2.0, 1e-6), "y2": (2.5, 1e-6)}, max_evaluations=20)
    assert not unreachable.success and "y1" in unreachable.message
    with pytest.raises(InputError, match="as many targets"):
        solve(model, {"a": (0, 1)}, {"y1": (1, 1), "y2": (1, 1)})


def test_constrained_calibration_stops_at_the_constraint():
    """Minimise (a - 2)² + (b - 1)² with a + b <= 2 (COBYQA): the answer is the foot of
    the perpendicular, a = 1.5, b = 0.5; success needs the constraint met."""
    def model(p):
        return {"fa": p["a"], "fb": p["b"], "sum": p["a"] + p["b"]}

    cal = calibrate(model, {"a": (0.0, 3.0), "b": (-1.0, 2.0)},
                    {"fa": (2.0, 1.0), "fb": (1.0, 1.0)}, constraints={"sum": 2.0},
                    max_evaluations=200)
    assert cal.success, cal.message
    assert cal.fitted["a"] == pytest.approx(1.5, abs=2e-3)
    assert cal.fitted["b"] == pytest.approx(0.5, abs=2e-3)
    assert cal.figures["sum"] <= 2.0 + 1e-9
