"""Bode plot and CSV of a driving-point impedance spectrum (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def spectrum_table(z: pd.Series) -> pd.DataFrame:
    """Columns Z_real, Z_imag, Z_abs [s/m²] and phase_deg, indexed by frequency [Hz]."""
    values = z.to_numpy()
    return pd.DataFrame({"Z_real": values.real, "Z_imag": values.imag,
                         "Z_abs": np.abs(values), "phase_deg": np.degrees(np.angle(values))},
                        index=pd.Index(z.index.to_numpy(dtype=float), name="frequency_hz"))


def plot_bode(z: pd.Series, path: str | Path, resonances=(), title: str = "") -> Path:
    """|Z| [s/m²] (log scale) and phase [°] against frequency [Hz], each resonance marked."""
    table = spectrum_table(z)
    fig, (ax_mag, ax_ph) = plt.subplots(2, 1, figsize=(9, 6), sharex=True,
                                        gridspec_kw={"height_ratios": [2, 1]})
    f = table.index.to_numpy()
    ax_mag.semilogy(f, table["Z_abs"], lw=1.0, color="tab:blue")
    ax_ph.plot(f, table["phase_deg"], lw=1.0, color="tab:blue")
    if len(resonances):  # one collection per axis: thousands of marks stay fast to draw
        for ax in (ax_mag, ax_ph):
            ax.vlines(np.asarray(resonances, dtype=float), 0.0, 1.0,
                      transform=ax.get_xaxis_transform(), colors="tab:red", lw=0.7,
                      linestyles="--", label="resonance" if ax is ax_mag else None)
        ax_mag.legend(fontsize=8, loc="upper right")
    ax_mag.set_ylabel("|Z| = |h/q| [s/m²]")
    ax_ph.set_ylabel("phase [°]")
    ax_ph.set_xlabel("frequency [Hz]")
    ax_ph.set_ylim(-95, 95)
    ax_mag.set_title(title or "Driving-point impedance")
    for ax in (ax_mag, ax_ph):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
