"""Design of experiments: the optimal Latin hypercube (hydronet.optimise.doe)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import qmc

from hydronet.errors import InputError
from hydronet.optimise.doe import latin_hypercube, unit_cube

# The paper's Table 3 design variables and bounds.
TABLE3 = {"K1_N_per_mm": (11.2, 13.2), "D1_mm": (90.0, 110.0), "m_kg": (2.4, 4.0),
          "K2_N_per_mm": (2.0, 6.0)}


@pytest.mark.parametrize("n", [50, 7])
def test_stratified_in_every_variable(n):
    """Latin hypercube definition (McKay, Beckman & Conover 1979): each of the n equal
    bins of every variable holds exactly one sample, and samples stay inside the bounds."""
    design = latin_hypercube(TABLE3, n=n, seed=3)
    assert list(design.columns) == list(TABLE3) and len(design) == n
    for name, (lo, hi) in TABLE3.items():
        values = design[name].to_numpy()
        assert np.all((values >= lo) & (values <= hi)), name
        bins = np.floor((values - lo) / (hi - lo) * n).astype(int)
        assert sorted(bins) == list(range(n)), name


def test_reproducible_from_seed():
    a = latin_hypercube(TABLE3, n=20, seed=11)
    b = latin_hypercube(TABLE3, n=20, seed=11)
    c = latin_hypercube(TABLE3, n=20, seed=12)
    assert a.equals(b)
    assert not np.allclose(a.to_numpy(), c.to_numpy())


def test_optimised_design_fills_space_better_than_plain_lhs():
    """The random-cd optimisation lowers the centred L2-discrepancy (Hickernell 1998).
    Over seeds 0-4 with n = 50, d = 4 the worst optimised design (observed 1.6e-3) must
    lie below 0.6 x the best plain Latin hypercube (observed 3.5e-3); the recorded
    discrepancy must equal scipy's, recomputed from the returned design, to 1e-12."""
    optimised, plain = [], []
    for seed in range(5):
        design = latin_hypercube(TABLE3, n=50, seed=seed)
        recomputed = qmc.discrepancy(unit_cube(design, TABLE3), method="CD")
        assert design.attrs["centred_discrepancy"] == pytest.approx(recomputed, abs=1e-12)
        optimised.append(recomputed)
        plain.append(latin_hypercube(TABLE3, n=50, seed=seed,
                                     optimise=False).attrs["centred_discrepancy"])
    assert max(optimised) < 0.6 * min(plain)


@pytest.mark.parametrize("bounds, n, seed, key", [
    ({}, 10, 0, "non-empty"),
    ({"K1": (13.2, 11.2)}, 10, 0, "'K1'"),
    ({"K1": (1.0, 1.0)}, 10, 0, "'K1'"),
    ({"D1": (90.0, float("nan"))}, 10, 0, "'D1'"),
    ({"m": (1.0,)}, 10, 0, "'m'"),
    ({"m": "ab"}, 10, 0, "'m'"),
    ({"m": (1.0, 2.0)}, 1, 0, "n must"),
    ({"m": (1.0, 2.0)}, 2.5, 0, "n must"),
    ({"m": (1.0, 2.0)}, True, 0, "n must"),
    ({"m": (1.0, 2.0)}, 10, -1, "seed"),
])
def test_bad_input_names_the_problem(bounds, n, seed, key):
    with pytest.raises(InputError, match=key):
        latin_hypercube(bounds, n=n, seed=seed)


def test_unit_cube_needs_every_variable():
    design = latin_hypercube(TABLE3, n=5, seed=0)
    with pytest.raises(InputError, match="Q"):
        unit_cube(design, {**TABLE3, "Q": (0.0, 1.0)})
