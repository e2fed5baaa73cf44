"""PNG figures of a transient run (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from hydronet.errors import InputError  # noqa: E402
from hydronet.transient.results import Results  # noqa: E402


def plot_heads(res: Results, path: str | Path, nodes: list[str] | None = None,
               title: str = "") -> Path:
    """Head [m] against time [s] at ``nodes`` (default: the five most affected of the
    recorded nodes)."""
    if not nodes:
        ranked = res.most_affected(len(res.envelope))
        nodes = [n for n in ranked if n in res.head.columns][:5]
    if not nodes:
        raise InputError("plot_heads: the run recorded no node's head (Transient.record)")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for n in nodes:
        ax.plot(res.head.index, res.head[n], lw=1.0, label=f"node {n}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("head [m]")
    ax.set_title(title or "Heads at the most affected nodes")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=min(len(nodes), 3))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_envelope(res: Results, path: str | Path, initial_pressure=None,
                  title: str = "") -> Path:
    """Maximum and minimum pressure head [m] of every node, ranked by the maximum, with
    ``initial_pressure`` [m] (a Series by node id) if given."""
    env = res.envelope.sort_values("pressure_max", ascending=False)
    rank = range(len(env))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.fill_between(rank, env["pressure_min"], env["pressure_max"], color="tab:blue",
                    alpha=0.25, label="envelope")
    ax.plot(rank, env["pressure_max"], color="tab:red", lw=1.0, label="maximum")
    ax.plot(rank, env["pressure_min"], color="tab:blue", lw=1.0, label="minimum")
    if initial_pressure is not None:  # nodes not given (not recorded) leave gaps
        initial = pd.Series(initial_pressure).reindex(env.index)
        ax.plot(rank, initial.to_numpy(float), color="k", lw=0.8, label="initial")
    ax.axhline(0.0, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("nodes, ranked by maximum pressure")
    ax.set_ylabel("pressure head [m]")
    ax.set_title(title or "Pressure envelope")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
