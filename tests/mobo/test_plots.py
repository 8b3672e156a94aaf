"""Figures read at a glance: zoomed fronts, the far reference point at the edge, labels apart."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mobo import plots
from mobo.metrics import Normalization

REF = (22.0, 105.6)


class _Study:
    def __init__(self, strategy, points, alphas):
        self.strategy, self.label = strategy, strategy
        self.points, self.point_alphas = np.array(points, dtype=float), list(alphas)


def _boxes(texts):
    r = texts[0].figure.canvas.get_renderer() if texts else None
    return [t.get_window_extent(r) for t in texts]


def test_labels_never_overlap_and_stay_inside():
    plt = plots._plt()
    fig, ax = plt.subplots(figsize=(5, 4))
    rng = np.random.default_rng(0)
    pts = np.vstack([rng.normal(3.0, 0.15, size=(25, 2)), rng.uniform(0, 10, size=(15, 2))])
    ax.scatter(pts[:, 0], pts[:, 1])
    ax.set_xlim(-1, 11)
    ax.set_ylim(-1, 11)
    fig.tight_layout()
    placed = plots.place_labels(ax, [(x, y, f"{k / 40:.2f}", "k") for k, (x, y) in enumerate(pts)])
    boxes = _boxes(placed)
    assert 15 <= len(placed) < len(pts)  # the crowded cluster cannot hold them all: some dropped
    for a, b in itertools.combinations(boxes, 2):
        assert not a.overlaps(b)
    frame = ax.get_window_extent(fig.canvas.get_renderer())
    assert all(
        frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0 and b.y1 <= frame.y1
        for b in boxes
    )
    plt.close(fig)


def test_front_is_zoomed_and_the_far_reference_marked_at_the_edge():
    grid = _Study(
        "grid",
        [(3.0, 13.0), (3.3, 7.0), (4.5, 3.0), (8.5, 1.9), (20.0, 0.0)],
        [0, 0.1, 0.4, 0.8, 1],
    )
    mobo = _Study("mobo", [(3.1, 10.0), (16.0, 0.5), (3.4, 5.6)], [0.04, 0.86, 0.13])
    norm = Normalization((3.0, 0.0), (20.0, 13.0), "results")
    fig, ax = plots.front_figure([grid, mobo], REF, None, norm)
    lo, hi = ax.get_ylim()
    assert hi < 20.0 < REF[1]  # zoomed to the fronts (and the normalized reference 14.3 W)
    assert hi > norm.raw_reference[1]
    notes = [t.get_text() for t in ax.texts if "off the axes" in t.get_text()]
    assert notes == ["paper HV reference (22.0 deg, 105.6 W): off the axes"]
    labels = [t for t in ax.texts if "off the axes" not in t.get_text()]
    assert {t.get_text() for t in labels} <= {
        "0.00",
        "0.10",
        "0.40",
        "0.80",
        "1.00",
        "0.04",
        "0.86",
        "0.13",
    }
    assert len(labels) == 8
    for a, b in itertools.combinations(_boxes(ax.texts), 2):
        assert not a.overlaps(b)
    plots._plt().close(fig)


def test_reference_inside_the_axes_is_a_plain_marker():
    s = _Study("grid", [(3.0, 13.0), (20.0, 0.0)], [0, 1])
    fig, ax = plots.front_figure([s], (21.0, 13.5))
    assert not [t for t in ax.texts if "off the axes" in t.get_text()]
    assert any("paper HV reference" in t.get_text() for t in ax.get_legend().get_texts())
    plots._plt().close(fig)


def test_repeat_figure_with_bands(tmp_path):
    k = np.arange(1, 6, dtype=float)
    bands = {"hypervolume_normalized": {"grid": (k, k / 5, k / 5 - 0.1, k / 5 + 0.1)}}
    p = plots.plot_repeat_progression(bands, {}, tmp_path / "r.png", "title")
    assert p.stat().st_size > 1000 and not list(tmp_path.glob(".*tmp"))


@pytest.mark.parametrize("n", [1, 3])
def test_save_is_atomic(tmp_path, n):
    plt = plots._plt()
    for _ in range(n):
        fig, ax = plt.subplots()
        plots._save(fig, tmp_path / "f.png")
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]


def test_repeat_bands_of_paired_differences(tmp_path):
    from types import SimpleNamespace as R

    from mobo.repeat_report import _bands

    # two seeds, two trials: x - grid = (0.1, 0.3) after trial 1 and (0.2, 0.2) after trial 2
    vals = {
        ("grid", 0): (0.5, 0.6),
        ("grid", 1): (0.4, 0.7),
        ("x", 0): (0.6, 0.8),
        ("x", 1): (0.7, 0.9),
    }
    rows = [
        R(
            strategy=s,
            seed=seed,
            trials=k + 1,
            hypervolume_normalized=v[k],
            hypervolume=0.0,
            igd_plus=0.0,
        )
        for (s, seed), v in vals.items()
        for k in range(2)
    ]
    d = _bands(rows, ["grid", "x"], against="grid")["hypervolume_normalized"]
    assert list(d) == ["x"]
    k, mean, lo, hi = d["x"]
    np.testing.assert_allclose(mean, [0.2, 0.2])
    assert hi[0] > 0.2 > lo[0] and lo[1] == pytest.approx(0.2) == hi[1]  # no spread at trial 2
    p = plots.plot_repeat_progression(
        _bands(rows, ["grid", "x"]),
        {},
        tmp_path / "r.png",
        differences=_bands(rows, ["grid", "x"], "grid"),
    )
    assert p.stat().st_size > 1000
