"""Surrogates and optimisers chosen by name in a study's ``[surrogate]`` / ``[optimiser]``.

Surrogates (``fit(X, Y)``, ``predict(X) -> Y``; X in the design variables' units, Y one
column per output):

``gp``           ``hydronet.optimise.surrogate.GaussianProcess`` (scikit-learn reference);
``mlp``          ``hydronet.optimise.surrogate.MLP`` (scikit-learn reference);
``mean``         ``hydronet.optimise.surrogate.MeanPredictor`` (the baseline);
``bp``           ``hydronet.optimise.bpnet.BPNetwork`` (the paper's 4-16-3 network);
``ltiwoa-bp``    ``hydronet.optimise.bpnet.LTIWOABPNetwork`` (its L-TIWOA initialisation);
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

from hydronet.errors import InputError

SURROGATES = {"gp": "hydronet.optimise.surrogate:GaussianProcess",
              "mlp": "hydronet.optimise.surrogate:MLP",
              "mean": "hydronet.optimise.surrogate:MeanPredictor",
              "bp": "hydronet.optimise.bpnet:BPNetwork",
              "ltiwoa-bp": "hydronet.optimise.bpnet:LTIWOABPNetwork"}
OPTIMISERS = {"nsga2": "pymoo.algorithms.moo.nsga2:NSGA2",
              "imocoa": "hydronet.optimise.algorithms.imocoa:IMOCOA"}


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
