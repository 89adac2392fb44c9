"""``warpdamp modes CONFIG.toml``: print the beam's mode table and plot its mode shapes."""

from __future__ import annotations

import sys

import numpy as np

from .builder import build_modal_model, mesh_warning


def register(sub) -> None:
    """Add the ``modes`` subcommand to an argparse subparsers object."""
    p = sub.add_parser("modes", help="print the beam's modes (frequency, damping, mass, psi at sensors) "
                                     "and plot the mode shapes")
    p.add_argument("config", help="TOML config file; its [beam] table (and [sensors], [drive])")
    p.add_argument("-o", "--plot", default="modes.png", help="PNG of the mode shapes (default: modes.png)")
    p.add_argument("--max-modes", type=int, default=6, help="modes drawn in the plot (default: 6)")
    p.set_defaults(func=run_modes)


def mode_table(model, sensors, drive) -> str:
    """The mode table: frequency, damping, generalized mass, psi at the drive and the sensors."""
    head = f"{'mode':>4} {'f [Hz]':>10} {'zeta [-]':>9} {'m [kg]':>10} {'psi(drive)':>11}"
    head += "".join(f" {f'psi({y:g})':>11}" for y in sensors)
    ys = np.array([drive] + list(sensors))
    psi = model.shape(ys)
    lines = [head]
    for i in range(model.n_modes):
        row = f"{i + 1:>4} {model.frequency_hz[i]:>10.2f} {model.zeta[i]:>9.4f} {model.mass[i]:>10.4g}"
        row += "".join(f" {v:>11.4g}" for v in psi[:, i])
        lines.append(row)
    return "\n".join(lines)


def run_modes(args) -> int:
    from ..config import load_config

    cfg = load_config(args.config).data  # the whole config is validated, positions on the beam included
    model = build_modal_model(cfg["beam"])
    msg = mesh_warning(cfg["beam"], model.n_modes)
    if msg:
        print(f"warpdamp: warning: {msg}", file=sys.stderr)
    sensors = [float(y) for y in cfg["sensors"]["positions"]]
    drive = float(cfg["drive"]["position"])
    print(f"beam: {cfg.get('beam', {}).get('model', 'sandwich')}, length {model.length:g} m, "
          f"{model.n_modes} modes; psi in the model's units (kg^-1/2 when m = 1)")
    print(mode_table(model, sensors, drive))
    plot_mode_shapes(model, args.plot, sensors, drive, max_modes=args.max_modes)
    print(f"mode shapes written to {args.plot}")
    return 0


def plot_mode_shapes(model, path, sensors=(), drive=None, max_modes: int = 8) -> None:
    """Write a PNG of the first ``max_modes`` mode shapes, each scaled to a unit maximum."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    y = np.linspace(0.0, model.length, 400)
    psi = model.shape(y)[:, :max_modes]
    fig = Figure(figsize=(7, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for i in range(psi.shape[1]):
        s = psi[:, i] / np.max(np.abs(psi[:, i]))
        ax.plot(y, s, label=f"{i + 1}: {model.frequency_hz[i]:.1f} Hz")
    for ys in sensors:
        ax.axvline(ys, color="0.6", lw=0.8, ls=":")
    if drive is not None:
        ax.axvline(drive, color="k", lw=1.0, ls="--", label="drive")
    ax.axhline(0.0, color="0.3", lw=0.5)
    ax.set_xlabel("y [m] (root at 0)")
    ax.set_ylabel("psi / max|psi| [-]")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
