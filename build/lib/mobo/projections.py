"""Figures of a front over more than two objectives: pairwise projections and a 3-D scatter.

With ``k > 2`` objectives the 2-D front figure of :mod:`mobo.plots` would
show one projection only. :func:`plot_front_pairs` draws every pair of
objectives (``k (k - 1) / 2`` panels): all sampled points hollow, the
study's front (non-dominated in all ``k`` objectives, feasible trials only)
filled, infeasible trials as crosses; a front point may look dominated in a
projection, since it is better in another objective. :func:`plot_front_3d`
draws the three objectives of a 3-objective study in one 3-D scatter.
Both take :class:`mobo.report.StudyData` and write one PNG (matplotlib, Agg).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from records import METRICS

from .metrics import pareto_front
from .plots import _limits, _plt, _save, _style

__all__ = ["front_pairs_figure", "plot_front_3d", "plot_front_pairs", "zoom_box"]


def _axis_label(name: str) -> str:
    return f"{name} [{METRICS[name].unit}]"


def front_pairs_figure(
    studies: Sequence[Any], objectives: Sequence[str], normalization: Any | None = None
) -> tuple[Any, list[Any]]:
    """The figure of :func:`plot_front_pairs`, unsaved: ``(figure, axes)`` (one per pair, in
    the order of :func:`itertools.combinations`)."""
    plt = _plt()
    pairs = list(combinations(range(len(objectives)), 2))
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.6 * len(pairs), 4.4), squeeze=False)
    axes = list(axes[0])
    norm_ref = tuple(normalization.raw_reference) if normalization is not None else None
    for s in studies:
        st = _style(s.strategy)
        pts, front = s.points, s.feasible_points
        front = pareto_front(front) if len(front) else front
        bad = s.infeasible_points
        for ax, (i, j) in zip(axes, pairs, strict=True):
            if len(pts):
                ax.scatter(
                    pts[:, i],
                    pts[:, j],
                    facecolors="none",
                    edgecolors=st["color"],
                    marker=st["marker"],
                    s=40,
                    label=f"{s.label}: all trials ({len(pts)})",
                )
            if len(front):
                ax.scatter(
                    front[:, i],
                    front[:, j],
                    color=st["color"],
                    marker=st["marker"],
                    s=40,
                    label=f"{s.label}: Pareto front ({len(front)})",
                )
            if len(bad):
                ax.scatter(
                    bad[:, i],
                    bad[:, j],
                    color=st["color"],
                    marker="x",
                    s=50,
                    label=f"{s.label}: infeasible ({len(bad)})",
                )
    box = zoom_box(studies, norm_ref)
    everything = [s.points for s in studies if len(s.points)]
    for ax, (i, j) in zip(axes, pairs, strict=True):
        if norm_ref is not None:
            ax.scatter(
                [norm_ref[i]],
                [norm_ref[j]],
                marker="P",
                color="tab:red",
                s=50,
                label="normalized HV reference",
            )
        if box is not None:
            (x0, x1), (y0, y1) = box[i], box[j]
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            allp = np.vstack(everything) if everything else np.empty((0, len(objectives)))
            out = int(
                np.sum(
                    (allp[:, i] < x0) | (allp[:, i] > x1) | (allp[:, j] < y0) | (allp[:, j] > y1)
                )
            )
            if out:
                ax.text(
                    0.98,
                    0.98,
                    f"{out} trial(s) beyond the axes",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=7,
                    color="0.35",
                )
        ax.set_xlabel(_axis_label(objectives[i]))
        ax.set_ylabel(_axis_label(objectives[j]))
        ax.grid(alpha=0.3)
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("Sampled policies and Pareto fronts, projected on each pair of objectives")
    return fig, axes


def zoom_box(
    studies: Sequence[Any], norm_ref: Sequence[float] | None = None
) -> list[tuple[float, float]] | None:
    """Axis limits per objective that show every study's Pareto front (feasible trials) and
    the normalized HV reference point; ``None`` when there is nothing to show.

    A policy far from the front (a beam that spins, thousands of degrees of error) would
    otherwise squeeze the front into a corner; such trials fall beyond the axes, and the
    panels say how many. Without any front the limits span all sampled points.
    """
    fronts = [pareto_front(s.feasible_points) for s in studies if len(s.feasible_points)]
    shown = fronts or [s.points for s in studies if len(s.points)]
    if not shown:
        return None
    if norm_ref is not None:
        shown = [*shown, np.array([norm_ref], dtype=float)]
    allp = np.vstack(shown)
    return [_limits(allp[:, k]) for k in range(allp.shape[1])]


def plot_front_pairs(
    studies: Sequence[Any],
    objectives: Sequence[str],
    path: Path,
    normalization: Any | None = None,
) -> Path:
    """Every pair of objectives: all sampled points, each study's front, infeasible trials."""
    fig, _ = front_pairs_figure(studies, objectives, normalization)
    return _save(fig, path)


def plot_front_3d(studies: Sequence[Any], objectives: Sequence[str], path: Path) -> Path:
    """The sampled points (hollow) and each study's front (filled) of a 3-objective study in 3-D,
    zoomed to the fronts (:func:`zoom_box`; 3-D axes do not clip, so trials beyond them are left
    out and the title says how many).

    Raises:
        ValueError: not three objectives.
    """
    if len(objectives) != 3:
        raise ValueError(f"a 3-D scatter needs 3 objectives, got {list(objectives)}")
    plt = _plt()
    fig = plt.figure(figsize=(8.5, 7.0))
    ax = fig.add_subplot(projection="3d")
    box = zoom_box(studies)

    def inside(p: np.ndarray) -> np.ndarray:
        if box is None or not len(p):
            return p
        keep = np.all([(p[:, k] >= lo) & (p[:, k] <= hi) for k, (lo, hi) in enumerate(box)], 0)
        return p[keep]

    beyond = 0
    for s in studies:
        st = _style(s.strategy)
        pts = inside(s.points)
        beyond += len(s.points) - len(pts)
        if len(pts):
            ax.scatter(
                pts[:, 0],
                pts[:, 1],
                pts[:, 2],
                facecolors="none",
                edgecolors=st["color"],
                marker=st["marker"],
                s=30,
                label=f"{s.label}: all trials ({len(s.points)})",
            )
        if len(s.feasible_points):
            f = pareto_front(s.feasible_points)
            ax.scatter(
                f[:, 0],
                f[:, 1],
                f[:, 2],
                color=st["color"],
                marker=st["marker"],
                s=40,
                depthshade=False,
                label=f"{s.label}: Pareto front ({len(f)})",
            )
    if box is not None:
        ax.set_xlim(*box[0])
        ax.set_ylim(*box[1])
        ax.set_zlim(*box[2])
    ax.set_xlabel(_axis_label(objectives[0]))
    ax.set_ylabel(_axis_label(objectives[1]))
    ax.set_zlabel(_axis_label(objectives[2]))
    ax.set_title(
        "Sampled policies and Pareto fronts in 3 objectives"
        + (f" ({beyond} trial(s) beyond the axes)" if beyond else "")
    )
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, path)
