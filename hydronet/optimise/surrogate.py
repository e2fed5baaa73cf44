"""Surrogates of the high-fidelity valve simulation: one small interface, several models.

Every surrogate maps design variables ``X`` (n samples x d variables) to objectives ``Y``
(n x m) and offers

    model.fit(X, Y) -> model          # learns from arrays or DataFrames
    model.predict(X) -> ndarray (n, m)

Inputs and outputs are normalised inside each model (see ``MinMaxScaler``), so X and Y
keep whatever units the study uses. This module holds the interface, the scaler, the
shape checks, the mean predictor (the baseline any surrogate must beat) and the two
reference surrogates from scikit-learn:

* ``GaussianProcess`` - one GP per objective, kernel C * Matern(nu=2.5, one length scale
  per input) + white noise, hyperparameters by maximum marginal likelihood with restarts;
* ``MLP`` - scikit-learn's MLPRegressor, one tanh hidden layer of 16, L-BFGS, L2 penalty.

The paper's BP network and its L-TIWOA-initialised variant live in
``hydronet.optimise.bpnet`` (which builds on this module, never the other way round);
cross-validation and metrics in
``hydronet.optimise.crossval``.
"""

from __future__ import annotations

import warnings

import numpy as np

from hydronet.errors import InputError


def as_matrix(data, name: str, columns: int | None = None) -> np.ndarray:
    """``data`` (array-like or DataFrame) as a finite 2-D float array; 1-D becomes one column.

    Raises InputError naming ``name`` for anything else, or if the column count differs
    from ``columns``.
    """
    try:
        array = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numeric, got {type(data).__name__}") from None
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise InputError(f"{name} must be a non-empty 2-D array (samples x columns), "
                         f"got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite values")
    if columns is not None and array.shape[1] != columns:
        raise InputError(f"{name} must have {columns} columns, got {array.shape[1]}")
    return array


def check_xy(X, Y) -> tuple[np.ndarray, np.ndarray]:
    """Validated training arrays: same number of rows, at least two samples."""
    X = as_matrix(X, "X")
    Y = as_matrix(Y, "Y")
    if X.shape[0] != Y.shape[0]:
        raise InputError(f"X has {X.shape[0]} samples but Y has {Y.shape[0]}")
    if X.shape[0] < 2:
        raise InputError("a surrogate needs at least 2 training samples")
    return X, Y


class MinMaxScaler:
    """Affine map of each column from its training range [min, max] to [-1, 1].

    (MATLAB's ``mapminmax`` convention, used with BP networks.) A constant column maps
    to 0. ``inverse`` undoes ``forward`` exactly.
    """

    def fit(self, A: np.ndarray) -> MinMaxScaler:
        low, high = A.min(axis=0), A.max(axis=0)
        span = high - low
        self.centre = 0.5 * (high + low)
        self.half = np.where(span > 0.0, 0.5 * span, 1.0)
        return self

    def forward(self, A: np.ndarray) -> np.ndarray:
        return (A - self.centre) / self.half

    def inverse(self, Z: np.ndarray) -> np.ndarray:
        return Z * self.half + self.centre


def _one_blas_thread():
    """Context limiting BLAS to one thread: these matrices are tiny (tens of rows), and a
    multi-threaded BLAS on a loaded machine spends more time synchronising than computing
    (measured 3-10x slower fits with 2 threads on 2 busy cores)."""
    # deferred: heavy optional import (threadpoolctl)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


class Surrogate:
    """Base class: shape checks and normalisation around ``_fit``/``_predict``.

    Subclasses implement ``_fit(Xn, Yn)`` and ``_predict(Xn) -> Yn`` on normalised data
    (each column of Xn and Yn in [-1, 1] over the training set).
    """

    name = "surrogate"

    def fit(self, X, Y) -> Surrogate:
        """Learn the map X (n x d) -> Y (n x m); returns self."""
        X, Y = check_xy(X, Y)
        self.n_inputs, self.n_outputs = X.shape[1], Y.shape[1]
        self.x_scaler = MinMaxScaler().fit(X)
        self.y_scaler = MinMaxScaler().fit(Y)
        with _one_blas_thread():
            self._fit(self.x_scaler.forward(X), self.y_scaler.forward(Y))
        return self

    def predict(self, X) -> np.ndarray:
        """Predicted objectives, shape (n, m), in the units of the training Y."""
        if not hasattr(self, "x_scaler"):
            raise InputError(f"{self.name}: predict called before fit")
        X = as_matrix(X, "X", columns=self.n_inputs)
        with _one_blas_thread():
            Yn = np.asarray(self._predict(self.x_scaler.forward(X)), float)
        return self.y_scaler.inverse(Yn.reshape(X.shape[0], self.n_outputs))

    def _fit(self, Xn: np.ndarray, Yn: np.ndarray) -> None:  # pragma: no cover
        raise NotImplementedError

    def _predict(self, Xn: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


class MeanPredictor(Surrogate):
    """Predicts the training mean of every objective everywhere: the baseline."""

    name = "mean"

    def __init__(self, seed: int | None = None):
        self.seed = seed

    def _fit(self, Xn, Yn):
        self.mean = Yn.mean(axis=0)

    def _predict(self, Xn):
        return np.tile(self.mean, (Xn.shape[0], 1))


class GaussianProcess(Surrogate):
    """Gaussian-process regression, one independent GP per objective (scikit-learn).

    Kernel: ConstantKernel * Matern(nu, anisotropic length scales in [1e-2, 1e2] of the
    normalised inputs) + WhiteKernel (noise level in [1e-8, 1]); outputs are normalised
    to [-1, 1] before sklearn's own ``normalize_y``. Hyperparameters at their bounds (an
    input that does not matter, no noise) are accepted silently. ``restarts`` extra random starts of
    the marginal-likelihood optimiser, seeded by ``seed``.
    """

    name = "GP"

    def __init__(self, nu: float = 2.5, restarts: int = 3, seed: int | None = 0):
        self.nu, self.restarts, self.seed = nu, restarts, seed

    def _fit(self, Xn, Yn):
        # deferred: heavy optional import (sklearn)
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        d = Xn.shape[1]
        self.models = []
        for j in range(Yn.shape[1]):
            kernel = (ConstantKernel(1.0, (1e-3, 1e3))
                      * Matern(np.ones(d), (1e-2, 1e2), nu=self.nu)
                      + WhiteKernel(1e-4, (1e-8, 1.0)))
            gp = GaussianProcessRegressor(kernel, normalize_y=True,
                                          n_restarts_optimizer=self.restarts,
                                          random_state=None if self.seed is None
                                          else self.seed + j)
            with warnings.catch_warnings():   # a length scale at its bound is an answer
                warnings.simplefilter("ignore", ConvergenceWarning)
                self.models.append(gp.fit(Xn, Yn[:, j]))

    def _predict(self, Xn):
        return np.column_stack([gp.predict(Xn) for gp in self.models])


class MLP(Surrogate):
    """scikit-learn's MLPRegressor: hidden layers ``hidden`` (tanh), L-BFGS, L2 ``alpha``."""

    name = "MLP"

    def __init__(self, hidden: tuple[int, ...] = (16,), alpha: float = 1e-3,
                 max_iter: int = 2000, seed: int | None = 0):
        self.hidden, self.alpha, self.max_iter, self.seed = tuple(hidden), alpha, max_iter, seed

    def _fit(self, Xn, Yn):
        # deferred: heavy optional import (sklearn)
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPRegressor

        self.model = MLPRegressor(hidden_layer_sizes=self.hidden, activation="tanh",
                                  solver="lbfgs",
                                  alpha=self.alpha, max_iter=self.max_iter,
                                  random_state=self.seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.model.fit(Xn, Yn)

    def _predict(self, Xn):
        return self.model.predict(Xn)

