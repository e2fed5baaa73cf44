"""The MOC grid: segments, wave-speed adjustment and the automatic time step
(docs/design.md: N = max(1, round(L/(a·dt))), a' = L/(N·dt))."""

import numpy as np
import pandas as pd
import pytest

from hydronet.transient import grid as grid_law
from hydronet.transient.grid import auto_dt, make_grid


def test_segments_and_adjustment():
    length = pd.Series({"long": 1000.0, "odd": 1030.0, "stub": 0.5})
    speed = pd.Series({"long": 1000.0, "odd": 1000.0, "stub": 1000.0})
    grid = make_grid(length, speed, dt=0.01)
    assert grid.segments.to_dict() == {"long": 100, "odd": 103, "stub": 1}
    assert grid.adjustment["long"] == pytest.approx(0.0, abs=1e-12)
    assert grid.adjustment["stub"] == pytest.approx(0.5 / 0.01 / 1000.0 - 1.0)
    assert list(grid.exceeding.index) == ["stub"]
    assert grid.n_points == 101 + 104 + 2
    assert "stub" in grid.report()


def test_auto_dt_is_exact_for_one_pipe_and_ignores_stubs():
    """The automatic dt divides the single long pipe exactly; a 0.3 m stub does not
    shrink it (the stub takes a large adjustment instead and is reported)."""
    length = pd.Series({"main": 1234.0, "stub": 0.3})
    speed = pd.Series({"main": 1100.0, "stub": 1100.0})
    dt = auto_dt(length, speed)
    grid = make_grid(length, speed, dt)
    assert abs(grid.adjustment["main"]) < 1e-12
    assert dt > 0.01
    assert list(grid.exceeding.index) == ["stub"]


def test_auto_dt_meets_its_wave_speed_criteria(net3):
    """At the chosen dt at most 1 % of Net3's length is adjusted beyond ±5 % and the mean
    adjustment of the significant pipes is at most 0.1 %; a coarser grid (twice dt)
    breaks the mean criterion (so the criterion is what set dt)."""
    length, speed = net3.pipes["length"], net3.pipes["wave_speed"]
    choice = grid_law.choose_dt(length, speed, 20.0)
    grid = grid_law.make_grid(length, speed, choice.dt)
    assert grid.share_exceeding(length) <= grid_law.MAX_SHARE_BEYOND
    assert choice.mean_adjustment <= grid_law.MAX_MEAN_ADJUSTMENT
    assert choice.criterion == "wave speeds"
    coarse = grid_law.make_grid(length, speed, 2.0 * choice.dt).adjustment.abs()
    significant = grid_law.significant_pipes((length / speed).to_numpy(), length.to_numpy())
    w = np.where(significant, length.to_numpy(), 0.0)
    assert coarse.to_numpy() @ w / w.sum() > grid_law.MAX_MEAN_ADJUSTMENT


def test_choose_dt_divides_a_single_pipe_exactly():
    """For one pipe the chosen dt divides its travel time (no adjustment at all)."""
    length = pd.Series({"main": 1234.0})
    speed = pd.Series({"main": 1100.0})
    choice = grid_law.choose_dt(length, speed, 10.0)
    assert choice.criterion == "pipes"
    assert grid_law.make_grid(length, speed, choice.dt).max_adjustment < 1e-12


def test_coarse_grid_problem_names_share_and_a_fine_enough_dt():
    """A 5 s step on 1 km pipes (one segment each, wave speed -83 %) is a coarse grid; the
    dt it names keeps the share beyond ±15 % within 10 %."""
    length = pd.Series({"a": 1000.0, "b": 1500.0})
    speed = pd.Series({"a": 1200.0, "b": 1200.0})
    problem = grid_law.coarse_grid_problem(make_grid(length, speed, 5.0), length, speed)
    assert "100 % of the network's length by more than ±15 %" in problem
    fine = float(problem.split("dt ≤ ")[1].split(" ms")[0]) / 1000.0
    grid = make_grid(length, speed, fine)
    assert grid.share_exceeding(length, grid_law.COARSE_TOLERANCE) <= grid_law.COARSE_SHARE
    assert grid_law.coarse_grid_problem(make_grid(length, speed, 0.01), length, speed) is None


def test_event_resolution_of_a_given_dt():
    scales = [grid_law.TimeScale("a closure", 0.1), grid_law.TimeScale("a step", 0.0)]
    assert grid_law.coarse_event_problems(0.02, scales) == []
    (problem,) = grid_law.coarse_event_problems(0.05, scales)
    assert "a closure (100 ms) in 2 steps; dt ≤ 20 ms gives 5" in problem
