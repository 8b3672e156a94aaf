"""The report's figures (matplotlib, Agg backend, imported only here).

Every function takes plain data (:class:`StudyData` from :mod:`mobo.report`)
and writes one PNG; none reads a study folder itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "plot_alpha_objectives",
    "plot_front",
    "plot_progression",
    "plot_validation_traces",
]

_STYLE = {
    "grid": {"color": "tab:blue", "marker": "o"},
    "mobo": {"color": "tab:orange", "marker": "^"},
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    _plt().close(fig)
    return path


def plot_front(
    studies: Sequence[Any],
    reference: tuple[float, float],
    path: Path,
    classical: dict[str, Any] | None = None,
) -> Path:
    """All sampled points and each study's Pareto front in objective space."""
    from .metrics import pareto_front

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for s in studies:
        st = _STYLE.get(s.strategy, {"color": "tab:gray", "marker": "s"})
        pts = s.points
        if len(pts):
            ax.scatter(
                pts[:, 0],
                pts[:, 1],
                facecolors="none",
                edgecolors=st["color"],
                marker=st["marker"],
                s=45,
                label=f"{s.label}: all trials ({len(pts)})",
            )
            for (e, p), a in zip(pts, s.point_alphas, strict=True):
                ax.annotate(
                    f"{a:.2f}",
                    (e, p),
                    textcoords="offset points",
                    xytext=(4, 3),
                    fontsize=7,
                    color=st["color"],
                )
            f = pareto_front(pts)
            xs = np.concatenate([f[:, 0], [reference[0]]])
            ys = np.concatenate([f[:, 1], [f[-1, 1]]])
            ax.step(xs, ys, where="post", color=st["color"], lw=1.2, alpha=0.7)
            ax.scatter(
                f[:, 0],
                f[:, 1],
                color=st["color"],
                marker=st["marker"],
                s=45,
                label=f"{s.label}: Pareto front ({len(f)})",
            )
    if classical is not None:
        ax.scatter(
            [classical["tracking_error_deg"]],
            [classical["power_w"]],
            marker="*",
            s=180,
            color="k",
            label=classical.get("label", "classical controller"),
            zorder=5,
        )
    ax.scatter(
        [reference[0]], [reference[1]], marker="x", color="red", s=60, label="HV reference point"
    )
    ax.set_xlabel("tracking error f1 [deg] (mean |theta - theta_ref|)")
    ax.set_ylabel("power f2 [W] (mean electrical power)")
    ax.set_title("Sampled policies and Pareto fronts (labels: alpha)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_progression(studies: Sequence[Any], attr: str, ylabel: str, path: Path) -> Path:
    """A metric of the front after each trial, for each study."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for s in studies:
        st = _STYLE.get(s.strategy, {"color": "tab:gray", "marker": "s"})
        ys = [getattr(m, attr) for m in s.progression]
        ax.plot(range(1, len(ys) + 1), ys, marker=st["marker"], color=st["color"], label=s.label)
    if studies and studies[0].progression:
        final = getattr(studies[0].progression[-1], attr)
        ax.axhline(
            final,
            color=_STYLE.get(studies[0].strategy, {}).get("color", "gray"),
            ls=":",
            lw=1,
            label=f"{studies[0].label} final",
        )
    ax.set_xlabel("trial")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_alpha_objectives(studies: Sequence[Any], path: Path) -> Path:
    """alpha against each objective."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for s in studies:
        st = _STYLE.get(s.strategy, {"color": "tab:gray", "marker": "s"})
        for k, ax in enumerate(axes):
            if len(s.points):
                ax.scatter(
                    s.point_alphas,
                    s.points[:, k],
                    color=st["color"],
                    marker=st["marker"],
                    label=s.label,
                )
    axes[0].set_ylabel("tracking error [deg]")
    axes[1].set_ylabel("power [W]")
    for ax in axes:
        ax.set_xlabel("alpha (0 = tracking only, 1 = energy only)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_validation_traces(
    traces: Sequence[tuple[str, dict[str, np.ndarray]]], path: Path, title: str = ""
) -> Path:
    """Validation time series (pitch vs reference, voltage, power) of the front's policies."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for i, (label, tr) in enumerate(traces):
        color = plt.cm.viridis(i / max(1, len(traces) - 1))
        axes[0].plot(tr["time_s"], tr["theta_deg"], color=color, lw=1, label=label)
        axes[1].plot(tr["time_s"], tr["u_v"], color=color, lw=0.8)
        axes[2].plot(tr["time_s"], tr["power_w"], color=color, lw=0.8)
    if traces:
        axes[0].plot(
            traces[0][1]["time_s"], traces[0][1]["theta_ref_deg"], "k--", lw=1, label="reference"
        )
    axes[0].set_ylabel("pitch [deg]")
    axes[1].set_ylabel("voltage [V]")
    axes[2].set_ylabel("power [W]")
    axes[2].set_xlabel("time [s]")
    axes[0].legend(fontsize=7, ncol=2)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Validation profile: policies on the Pareto front {title}".strip())
    return _save(fig, path)
