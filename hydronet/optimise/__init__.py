"""Valve design optimisation per network node: design of experiments, high-fidelity
evaluations (dask), surrogates, multi-objective optimisers, verified Pareto fronts."""
