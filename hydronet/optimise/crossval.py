"""Accuracy of surrogates: MAE, MSE, RMSE and R² per objective, under k-fold CV.

    table = cross_validate({"BP": BPNetwork, "GP": GaussianProcess}, X, Y, k=5, seed=1,
                           objectives=["response_s", "peak_t_per_h", "deviation_t_per_h"])

The samples are shuffled with ``seed`` and dealt into ``k`` folds (sizes differ by at most
one); each fold is predicted by a model fitted on the other k-1 folds, so every sample
gets exactly one out-of-fold prediction. The metrics are computed once over all n
out-of-fold predictions of each objective, in the objective's own unit:

    MAE  = mean |y - y_hat|          MSE = mean (y - y_hat)^2       RMSE = sqrt(MSE)
    R²   = 1 - sum (y - y_hat)^2 / sum (y - mean y)^2

(R² against the mean of all n samples; a model no better than the mean scores <= ~0.)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from hydronet.errors import InputError
from hydronet.optimise.surrogate import Surrogate, as_matrix, check_xy

METRICS = ("MAE", "MSE", "RMSE", "R2")


def metrics(y_true, y_pred, objectives: Sequence[str] | None = None) -> pd.DataFrame:
    """MAE, MSE, RMSE, R² of each column of y_pred against y_true; one row per objective.

    A constant y_true column has no defined R²: it is reported as NaN.
    """
    y_true = as_matrix(y_true, "y_true")
    y_pred = as_matrix(y_pred, "y_pred")
    if y_true.shape != y_pred.shape:
        raise InputError(f"y_true has shape {y_true.shape} but y_pred {y_pred.shape}")
    names = _names(objectives, y_true.shape[1])
    err = y_pred - y_true
    mse = np.mean(err * err, axis=0)
    spread = np.sum((y_true - y_true.mean(axis=0)) ** 2, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(spread > 0.0, 1.0 - np.sum(err * err, axis=0) / spread, np.nan)
    table = pd.DataFrame({"MAE": np.mean(np.abs(err), axis=0), "MSE": mse,
                          "RMSE": np.sqrt(mse), "R2": r2}, index=pd.Index(names,
                                                                          name="objective"))
    return table


def _names(objectives: Sequence[str] | None, m: int) -> list[str]:
    if objectives is None:
        return [f"y{j}" for j in range(m)]
    names = [str(o) for o in objectives]
    if len(names) != m:
        raise InputError(f"{len(names)} objective names given for {m} objective columns")
    return names


def folds(n: int, k: int, seed: int | None) -> list[np.ndarray]:
    """Test indices of each of k folds of a seeded permutation of range(n)."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 2 <= k <= n:
        raise InputError(f"k-fold cross-validation needs an integer 2 <= k <= n = {n}, "
                         f"got k = {k!r}")
    order = np.random.default_rng(seed).permutation(n)
    return [np.sort(part) for part in np.array_split(order, k)]


def out_of_fold(factory: Callable[..., Surrogate], X, Y, k: int = 5,
                seed: int | None = 0) -> np.ndarray:
    """Out-of-fold predictions (n, m): fold i predicted by ``factory(seed=seed + i)``
    fitted on the other folds (``seed=None`` gives every fold's model ``seed=None``)."""
    X, Y = check_xy(X, Y)
    prediction = np.empty_like(Y)
    for i, test in enumerate(folds(X.shape[0], k, seed)):
        train = np.setdiff1d(np.arange(X.shape[0]), test)
        model = factory(seed=None if seed is None else seed + i)
        prediction[test] = model.fit(X[train], Y[train]).predict(X[test])
    return prediction


def cross_validate(models: Callable[..., Surrogate] | Mapping[str, Callable[..., Surrogate]],
                   X, Y, k: int = 5, seed: int | None = 0,
                   objectives: Sequence[str] | None = None) -> pd.DataFrame:
    """k-fold cross-validated metrics of one model factory or a mapping name -> factory.

    A factory is anything called as ``factory(seed=s)`` that returns an unfitted
    surrogate (a surrogate class itself, or ``functools.partial(BPNetwork, hidden=8)``).
    Every model sees the same folds. Returns one row per (model, objective) with columns
    model, objective, MAE, MSE, RMSE, R2. Column names of a DataFrame ``Y`` name the
    objectives unless ``objectives`` is given.
    """
    if objectives is None and isinstance(Y, pd.DataFrame):
        objectives = list(Y.columns)
    if not isinstance(models, Mapping):
        models = {getattr(models, "name", getattr(models, "__name__", "model")): models}
    if not models:
        raise InputError("cross_validate needs at least one model")
    X, Y = check_xy(X, Y)
    names = _names(objectives, Y.shape[1])
    rows = []
    for label, factory in models.items():
        if not callable(factory):
            raise InputError(f"model {label!r} is not a factory (callable)")
        table = metrics(Y, out_of_fold(factory, X, Y, k, seed), names).reset_index()
        table.insert(0, "model", str(label))
        rows.append(table)
    return pd.concat(rows, ignore_index=True)
