"""Surrogates (hydronet.optimise.surrogate, .bpnet, .crossval).

Analytic 4-input / 3-output test functions, each sampled on a 50-point optimal Latin
hypercube (the paper's sample count):

* ``valve_like`` (hydronet.optimise.analytic): the paper's Table 3 variables K1, D1, m, K2;
  a second-order response time, an overshoot peak flow and a smoothed |stable-flow
  deviation| (formulas in that module's docstring).
* ``generic`` on [-1, 1]^4: y0 = x1 + 2 x2 - x3 + x4/2 (linear),
  y1 = sin(pi x1 / 2) cos(pi x2 / 4) + x3 x4 (interaction),
  y2 = exp(-|x|^2 / 2) (a bump).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from hydronet.errors import InputError
from hydronet.optimise.analytic import VALVE_BOUNDS, VALVE_OBJECTIVES, valve_like
from hydronet.optimise.bpnet import BPNetwork, BPShape, LTIWOABPNetwork
from hydronet.optimise.crossval import cross_validate, folds, metrics, out_of_fold
from hydronet.optimise.doe import latin_hypercube
from hydronet.optimise.surrogate import MLP, GaussianProcess, MeanPredictor, MinMaxScaler

MODELS = {"BP": BPNetwork, "L-TIWOA-BP": LTIWOABPNetwork, "GP": GaussianProcess,
          "MLP": MLP}


def generic(X: np.ndarray) -> np.ndarray:
    x1, x2, x3, x4 = X.T
    return np.column_stack([x1 + 2 * x2 - x3 + 0.5 * x4,
                            np.sin(np.pi * x1 / 2) * np.cos(np.pi * x2 / 4) + x3 * x4,
                            np.exp(-0.5 * np.sum(X * X, axis=1))])


@pytest.fixture(scope="module")
def valve_data():
    X = latin_hypercube(VALVE_BOUNDS, n=50, seed=1).to_numpy()
    return X, valve_like(X)


@pytest.fixture(scope="module")
def generic_data():
    X = latin_hypercube({f"x{i}": (-1.0, 1.0) for i in range(1, 5)}, n=50, seed=2).to_numpy()
    return X, generic(X)


# --- metrics and folds against hand-worked values ------------------------------------

def test_metrics_hand_worked():
    """y = (1, 2, 3, 4), y_hat = (1.5, 2, 2, 5): errors (0.5, 0, -1, 1), so MAE = 2.5/4,
    MSE = 2.25/4, RMSE = 0.75, R² = 1 - 2.25/5 (sum of squares about the mean 2.5 is 5).
    A constant second column has no R² (NaN); its errors (0, 0, 0, 2): MAE 0.5, MSE 1."""
    y = np.array([[1.0, 7.0], [2.0, 7.0], [3.0, 7.0], [4.0, 7.0]])
    y_hat = np.array([[1.5, 7.0], [2.0, 7.0], [2.0, 7.0], [5.0, 9.0]])
    table = metrics(y, y_hat, ["a", "b"])
    assert table.loc["a", "MAE"] == pytest.approx(0.625, abs=1e-15)
    assert table.loc["a", "MSE"] == pytest.approx(0.5625, abs=1e-15)
    assert table.loc["a", "RMSE"] == pytest.approx(0.75, abs=1e-15)
    assert table.loc["a", "R2"] == pytest.approx(0.55, abs=1e-15)
    assert table.loc["b", "MAE"] == pytest.approx(0.5) and table.loc["b", "MSE"] == 1.0
    assert np.isnan(table.loc["b", "R2"])


def test_folds_partition_the_samples():
    parts = folds(23, 5, seed=4)
    assert sorted(np.concatenate(parts).tolist()) == list(range(23))
    assert sorted(len(p) for p in parts) == [4, 4, 5, 5, 5]
    assert all(np.array_equal(a, b) for a, b in zip(parts, folds(23, 5, seed=4), strict=True))


def test_leave_one_out_of_the_mean_predictor_is_exact():
    """Leaving sample i out, the mean predictor predicts (S - y_i)/(n - 1), an error of
    -n/(n-1) (y_i - mean): so R² = 1 - (n/(n-1))² exactly (n = 10: -0.2345679...)
    and the pooled MAE = n/(n-1) x mean |y - mean|."""
    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(10, 4)), rng.normal(size=(10, 3))
    table = cross_validate(MeanPredictor, X, Y, k=10, seed=0)
    assert np.allclose(table["R2"], 1.0 - (10 / 9) ** 2, atol=1e-12)
    assert np.allclose(table["MAE"], 10 / 9 * np.mean(np.abs(Y - Y.mean(axis=0)), axis=0),
                       atol=1e-12)
    assert list(table["model"].unique()) == ["mean"]


def test_bp_classes_resolve_by_their_study_names():
    """A study names them ``bp`` and ``ltiwoa-bp`` (``hydronet.optimise.plugins``); they
    live in ``bpnet``, which builds on ``surrogate`` (no import cycle: the surrogate module
    no longer re-exports them, see tests/test_layering.py)."""
    from hydronet.optimise import plugins

    assert plugins._resolve("bp", plugins.SURROGATES, "surrogate", "test") is BPNetwork
    assert plugins._resolve("ltiwoa-bp", plugins.SURROGATES, "surrogate",
                            "test") is LTIWOABPNetwork


def test_scaler_maps_training_range_to_unit_interval_and_back():
    A = np.array([[1.0, 5.0, 3.0], [3.0, -5.0, 3.0], [2.0, 0.0, 3.0]])
    scaler = MinMaxScaler().fit(A)
    Z = scaler.forward(A)
    assert np.allclose(Z.min(axis=0), [-1, -1, 0]) and np.allclose(Z.max(axis=0), [1, 1, 0])
    assert np.allclose(scaler.inverse(Z), A, atol=1e-14)


# --- the BP network itself ------------------------------------------------------------

@pytest.mark.parametrize("activation", ["tanh", "sigmoid"])
def test_backpropagated_gradient_matches_finite_differences(activation):
    """Central differences (h = 1e-6) of J(w) = MSE + l2 |W|² agree with the analytic
    back-propagated gradient to 1e-6 relative (truncation error ~h², rounding ~1e-10/h)."""
    shape = BPShape(4, 16, 3, activation)
    assert shape.size == 4 * 16 + 16 + 16 * 3 + 3 == 131     # the paper's 4-16-3 network
    rng = np.random.default_rng(5)
    X, Y, w = rng.uniform(-1, 1, (12, 4)), rng.uniform(-1, 1, (12, 3)), rng.normal(size=131)
    _, grad = shape.loss_and_grad(w, X, Y, l2=1e-2)
    numeric = np.empty_like(w)
    for i in range(w.size):
        step = np.zeros_like(w)
        step[i] = 1e-6
        numeric[i] = (shape.loss_and_grad(w + step, X, Y, 1e-2)[0]
                      - shape.loss_and_grad(w - step, X, Y, 1e-2)[0]) / 2e-6
    assert np.allclose(grad, numeric, rtol=1e-6, atol=1e-8)


def test_forward_pass_by_hand():
    """A 1-1-1 tanh network w1 = 2, b1 = -1, w2 = 3, b2 = 0.5 at x = 1 gives
    3 tanh(1) + 0.5 (normalised units)."""
    shape = BPShape(1, 1, 1)
    out = shape.forward(np.array([[1.0]]), np.array([[2.0, -1.0, 3.0, 0.5]]))
    assert out[0, 0, 0] == pytest.approx(3.0 * np.tanh(1.0) + 0.5, abs=1e-15)


def test_training_lowers_the_error(valve_data):
    X, Y = valve_data
    model = BPNetwork(seed=0).fit(X, Y)
    assert model.training_mse < 1e-2 * model.initial_mse[0]


def test_ltiwoa_search_beats_random_and_zero_initial_weights(valve_data):
    """The L-TIWOA start (best of 3000 whales) must have a lower training MSE than the
    all-zero network (which predicts mid-range, MSE 0.32 here) and than the median of
    Xavier-uniform draws (0.49 here); training then lowers it further."""
    X, Y = valve_data
    model = LTIWOABPNetwork(seed=0).fit(X, Y)
    assert model.search_evals == 3000
    Xn, Yn = model.x_scaler.forward(X), model.y_scaler.forward(Y)
    zero = model.shape.mse(Xn, Yn, np.zeros((1, model.shape.size)))[0]
    rng = np.random.default_rng(0)
    xavier = np.median(model.shape.mse(Xn, Yn, np.array([model.shape.xavier(rng)
                                                          for _ in range(100)])))
    assert model.search_mse == pytest.approx(model.initial_mse[0])
    assert model.search_mse < zero and model.search_mse < xavier
    assert model.training_mse < 1e-2 * model.search_mse


# --- accuracy: every surrogate beats the mean predictor -----------------------------------

@pytest.mark.parametrize("case, margin", [("valve", 0.2), ("generic", 0.6)])
def test_every_surrogate_beats_the_mean_predictor(case, margin, valve_data, generic_data):
    """5-fold CV, seed 1: on every objective each surrogate's RMSE is at most ``margin``
    x the mean predictor's (0.2 -> R² >= ~0.96 on the smooth valve-like case; 0.6 -> R² >=
    ~0.64 on the generic case, whose bump defeats scikit-learn's MLP most: R² 0.78)."""
    X, Y = valve_data if case == "valve" else generic_data
    table = cross_validate({"mean": MeanPredictor, **MODELS}, X, Y, k=5, seed=1)
    base = table[table.model == "mean"].set_index("objective")["RMSE"]
    for name in MODELS:
        rmse = table[table.model == name].set_index("objective")["RMSE"]
        assert np.all(rmse <= margin * base), (name, (rmse / base).round(3).to_dict())


# --- reproducibility ---------------------------------------------------------------------

@pytest.mark.parametrize("name", list(MODELS))
def test_reproducible_from_seed(name, generic_data):
    X, Y = generic_data
    factory = MODELS[name]
    first = factory(seed=3).fit(X[:30], Y[:30]).predict(X[30:])
    again = factory(seed=3).fit(X[:30], Y[:30]).predict(X[30:])
    assert np.array_equal(first, again)
    if name in ("BP", "L-TIWOA-BP", "MLP"):    # a GP's fit hardly depends on its restarts
        other = factory(seed=4).fit(X[:30], Y[:30]).predict(X[30:])
        assert not np.allclose(first, other)


def test_cross_validation_reproducible_and_named(valve_data):
    X, Y = valve_data
    small = functools.partial(BPNetwork, hidden=4, max_iter=200)
    a = cross_validate({"bp4": small}, X, Y, k=4, seed=7, objectives=VALVE_OBJECTIVES)
    b = cross_validate({"bp4": small}, X, Y, k=4, seed=7, objectives=VALVE_OBJECTIVES)
    assert a.equals(b)
    assert list(a.columns) == ["model", "objective", "MAE", "MSE", "RMSE", "R2"]
    assert list(a.objective) == VALVE_OBJECTIVES
    c = out_of_fold(small, X, Y, k=4, seed=8)
    assert not np.allclose(c, out_of_fold(small, X, Y, k=4, seed=7))


# --- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize("X, Y, match", [
    (np.zeros((5, 4, 1)), np.zeros((5, 3)), "2-D"),
    (np.zeros((5, 4)), np.zeros((6, 3)), "5 samples but Y has 6"),
    (np.zeros((1, 4)), np.zeros((1, 3)), "at least 2"),
    (np.full((5, 4), np.nan), np.zeros((5, 3)), "NaN"),
    ([["a", "b"], ["c", "d"]], np.zeros((2, 3)), "numeric"),
    (np.zeros((0, 4)), np.zeros((0, 3)), "non-empty"),
])
def test_bad_training_shapes_raise_input_error(X, Y, match):
    for factory in (BPNetwork, GaussianProcess, MeanPredictor):
        with pytest.raises(InputError, match=match):
            factory().fit(X, Y)


def test_bad_prediction_and_cv_input(valve_data):
    X, Y = valve_data
    model = BPNetwork(hidden=2, max_iter=5).fit(X, Y)
    with pytest.raises(InputError, match="4 columns"):
        model.predict(X[:, :3])
    with pytest.raises(InputError, match="before fit"):
        BPNetwork().predict(X)
    with pytest.raises(InputError, match="k = 1"):
        cross_validate(MeanPredictor, X, Y, k=1)
    with pytest.raises(InputError, match="2 objective names"):
        cross_validate(MeanPredictor, X, Y, objectives=["a", "b"])
    with pytest.raises(InputError, match="shape"):
        metrics(Y, Y[:, :2])
    with pytest.raises(InputError, match="activation"):
        BPNetwork(activation="relu").fit(X, Y)
