"""Figures of the paper's Section VI from simulation results (PNG, matplotlib Agg)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ident.simulate.core import SimulationResult
from ident.simulate.experiments import PAPER_NAMES


def _estimates(result: SimulationResult, title: str, path: Path) -> Path:
    free = [j for j in range(result.parameterization.n) if not result.parameterization.known[j]]
    fig, axes = plt.subplots(len(free), 1, figsize=(7, 1.6 * len(free) + 0.6), sharex=True)
    for ax, j in zip(axes, free, strict=True):
        ax.plot(result.time, result.estimates[:, j], "-", lw=1.2, label="estimate")
        ax.axhline(result.true_values[j], ls="--", color="k", lw=0.9, label="actual")
        ax.set_ylabel(
            PAPER_NAMES[j] if j < len(PAPER_NAMES) else result.parameterization.names[j], fontsize=7
        )
    axes[0].set_title(title, fontsize=9)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _tracking(result: SimulationResult, title: str, path: Path) -> Path:
    n = result.q.shape[1]
    fig, axes = plt.subplots(n, 2, figsize=(9, 1.9 * n + 0.6), sharex=True)
    for i in range(n):
        axes[i, 0].plot(result.time, result.q_d[:, i], "--", color="k", lw=0.9, label="desired")
        axes[i, 0].plot(result.time, result.q[:, i], "-", lw=1.1, label="actual")
        axes[i, 0].set_ylabel(f"q{i + 1} [rad]")
        axes[i, 1].plot(result.time, result.tracking_error[:, i], "-", lw=1.0)
        axes[i, 1].set_ylabel(f"e{i + 1} [rad]")
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(title, fontsize=9)
    axes[0, 1].set_title("tracking error q - q_d", fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _prediction(result: SimulationResult, axes_names, title: str, path: Path) -> Path:
    k = result.prediction_error.shape[1]
    fig, axes = plt.subplots(k, 1, figsize=(7, 1.6 * k + 0.6), sharex=True)
    units = {"f": "N", "t": "N·m"}
    for r, ax in enumerate(axes):
        name = axes_names[r]
        ax.plot(result.time, result.prediction_error[:, r], lw=1.0)
        ax.set_ylabel(f"eps {name.upper()} [{units[name[0]]}]", fontsize=8)
    axes[0].set_title(title, fontsize=9)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def paper_figures(
    vi_a: SimulationResult,
    vi_b: SimulationResult,
    out_dir: str | os.PathLike,
    axes_names=("fx", "fy", "tz"),
) -> list[Path]:
    """Write ``fig2.png`` .. ``fig6.png`` as in the paper and return their paths.

    fig2: VI-A parameter estimates vs dashed actual values; fig3: VI-A joint tracking and
    errors; fig4: VI-B tracking; fig5: VI-B estimates; fig6: VI-B base-wrench prediction errors.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        _estimates(
            vi_a,
            "Fig. 2: online identification (PD+), estimates vs actual (dashed)",
            out / "fig2.png",
        ),
        _tracking(
            vi_a, "Fig. 3: PD+ with online estimates: desired (dashed) and actual", out / "fig3.png"
        ),
        _tracking(
            vi_b, "Fig. 4: composite adaptive: desired (dashed) and actual", out / "fig4.png"
        ),
        _estimates(
            vi_b, "Fig. 5: composite adaptive, estimates vs actual (dashed)", out / "fig5.png"
        ),
        _prediction(
            vi_b,
            axes_names,
            "Fig. 6: composite adaptive, base-wrench prediction errors",
            out / "fig6.png",
        ),
    ]


def estimates_figure(result: SimulationResult, path: str | os.PathLike, title: str) -> Path:
    """Estimates vs actual values of any run (e.g. the Fourier excitation)."""
    return _estimates(result, title, Path(path))


def ctm_ls_figures(result: SimulationResult, out: str | os.PathLike) -> list[Path]:
    """``ctm_ls_tracking.png`` and ``ctm_ls_estimates.png`` of the computed-torque +
    online least-squares run, drawn as the paper's Figs. 3 and 2 are for PD+."""
    out = Path(out)
    return [
        _tracking(
            result,
            "Computed torque + online LS: desired (dashed) and actual",
            out / "ctm_ls_tracking.png",
        ),
        _estimates(
            result,
            "Computed torque + online LS (base wrench), estimates vs actual (dashed)",
            out / "ctm_ls_estimates.png",
        ),
    ]
