"""Surrogates and optimisers chosen by name in a study's ``[surrogate]`` / ``[optimiser]``.

Surrogates (``fit(X, Y)``, ``predict(X) -> Y``; X in the design variables' units, Y one
column per output):

``gp``           :class:`GaussianProcess` below (scikit-learn, the reference);
``bp``           ``hydronet.optimise.surrogate.BPNetwork`` (the paper's 4-16-3 network);
``ltiwoa-bp``    ``hydronet.optimise.surrogate.LTIWOABPNetwork``;
``module:Class`` any class with that interface.

Other keys of ``[surrogate]`` go to the constructor, except ``cv_folds`` (the k of the
k-fold cross-validation reported in surrogate_metrics.csv, default 5).

Optimisers (pymoo algorithms): ``nsga2`` (pymoo's NSGA-II), ``imocoa``
(``hydronet.optimise.algorithms.imocoa.IMOCOA``) or ``module:Class``. Every other key of
the table is passed to the constructor (``population`` -> ``pop_size``; ``generations`` is
the termination, not a constructor argument).
"""

from __future__ import annotations

import importlib

import numpy as np

from hydronet.errors import InputError

SURROGATES = {"gp": "hydronet.optimise.plugins:GaussianProcess",
              "bp": "hydronet.optimise.surrogate:BPNetwork",
              "ltiwoa-bp": "hydronet.optimise.surrogate:LTIWOABPNetwork"}
OPTIMISERS = {"nsga2": "pymoo.algorithms.moo.nsga2:NSGA2",
              "imocoa": "hydronet.optimise.algorithms.imocoa:IMOCOA"}


class GaussianProcess:
    """Independent Gaussian processes per output (scikit-learn), inputs scaled to the unit
    cube by the training data's range, outputs standardised; Matérn 5/2 kernel with one
    length scale per input plus a white-noise term, hyper-parameters by maximum likelihood
    with restarts from ``seed``."""

    def __init__(self, seed: int = 0, restarts: int = 1):
        self.seed = seed
        self.restarts = restarts

    def fit(self, X, Y) -> GaussianProcess:
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        X, Y = np.asarray(X, float), np.asarray(Y, float)
        self.low, span = X.min(axis=0), np.ptp(X, axis=0)
        self.span = np.where(span > 0, span, 1.0)
        self.mean, std = Y.mean(axis=0), Y.std(axis=0)
        self.std = np.where(std > 0, std, 1.0)
        U, Z = (X - self.low) / self.span, (Y - self.mean) / self.std
        self.models = []
        for j in range(Y.shape[1]):
            kernel = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
                np.full(X.shape[1], 0.5), (1e-2, 1e2), nu=2.5) + WhiteKernel(1e-3, (1e-8, 1.0))
            gp = GaussianProcessRegressor(kernel, n_restarts_optimizer=self.restarts,
                                          random_state=self.seed + j)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                self.models.append(gp.fit(U, Z[:, j]))
        return self

    def predict(self, X) -> np.ndarray:
        U = (np.asarray(X, float) - self.low) / self.span
        Z = np.column_stack([m.predict(U) for m in self.models])
        return Z * self.std + self.mean


def _resolve(name: str, table: dict, what: str, where: str):
    target = table.get(name, name)
    if ":" not in target:
        raise InputError(f"{where}: {what} {name!r} is unknown; expected one of "
                         f"{', '.join(table)} or 'module:Class'")
    module, cls = target.split(":", 1)
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"{where}: {what} {name!r} ({target}) is not available: {exc}"
                         ) from None


def make_surrogate(options: dict, seed: int, where: str = "study"):
    """A fresh surrogate from the study's ``[surrogate]`` table."""
    cls = _resolve(options["name"], SURROGATES, "surrogate", where)
    kwargs = {k: v for k, v in options.items() if k not in ("name", "cv_folds")}
    try:
        return cls(seed=seed, **kwargs)
    except TypeError:
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise InputError(f"{where}: [surrogate] options {kwargs}: {exc}") from None


def make_optimiser(options: dict, seed: int, where: str = "study"):
    """(pymoo algorithm, number of generations) from the study's ``[optimiser]`` table."""
    cls = _resolve(options["name"], OPTIMISERS, "optimiser", where)
    kwargs = {k: v for k, v in options.items() if k not in ("name", "population",
                                                              "generations")}
    kwargs["pop_size"] = int(options.get("population", 40))
    try:
        algorithm = cls(**kwargs)
    except TypeError as exc:
        raise InputError(f"{where}: [optimiser] options {kwargs}: {exc}") from None
    return algorithm, int(options.get("generations", 60))
