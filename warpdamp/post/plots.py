"""FRF plots in the paper's style (Figs. 6-11): log magnitude in g/N against frequency in Hz.

matplotlib is imported inside the functions and drawn on an Agg canvas of its own (``matplotlib.figure
.Figure``), so importing warpdamp chooses no backend and touches no global pyplot state.
"""

from __future__ import annotations

import numpy as np


def plot_frfs(curves, path, f_range=(0.0, 1000.0), units: str = "g/N", title: str | None = None,
              coherence=None, dpi: int = 150):
    """Overlay FRF magnitudes on a log axis and save a PNG.

    Args:
        curves: sequence of ``(f [Hz] (n_freq,), H complex or magnitude (n_freq,), label)``, e.g. bare beam
            and treated beam, or test and simulation
        path: output PNG path
        f_range: x-axis limits [Hz] (paper: 0-1000 Hz)
        units: magnitude units for the y label
        title: figure title
        coherence: optional sequence of ``(f, gamma^2, label)`` drawn in a lower panel
        dpi: resolution

    Returns:
        the path written
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 5.0 if coherence else 4.0))
    FigureCanvasAgg(fig)
    if coherence:
        ax, axc = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    else:
        ax, axc = fig.subplots(1, 1), None
    styles = ["-", "--", "-.", ":"]
    for i, (f, H, label) in enumerate(curves):
        f = np.asarray(f)
        sel = (f >= f_range[0]) & (f <= f_range[1]) & (f > 0)
        ax.semilogy(f[sel], np.abs(np.asarray(H))[sel], styles[i % 4], lw=1.0, label=label)
    ax.set_xlim(*f_range)
    ax.set_ylabel(f"Accelerance [{units}]" if units == "g/N" else f"|H| [{units}]")
    ax.grid(True, which="both", lw=0.3)
    if title:
        ax.set_title(title)
    if len(curves) > 1 or any(c[2] for c in curves):
        ax.legend(fontsize=8)
    if axc is not None:
        for f, g2, label in coherence:
            f = np.asarray(f)
            sel = (f >= f_range[0]) & (f <= f_range[1])
            axc.plot(f[sel], np.asarray(g2)[sel], lw=0.8, label=label)
        axc.set_ylim(0.0, 1.05)
        axc.set_ylabel("Coherence [-]")
        axc.grid(True, lw=0.3)
        axc.set_xlabel("Frequency [Hz]")
    else:
        ax.set_xlabel("Frequency [Hz]")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path
