"""The campaign report at small sample counts: a CDF with one run per grid point, log-axis
labels that never overlap, honest p-values at n = 3, and an empty sensitivity table that names
the random parameters."""

from __future__ import annotations

import doctest
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402
import pytest  # noqa: E402

from quad_mpc.tools.campaign import report  # noqa: E402


def table(values: list[list[float]]) -> pa.Table:
    """One row per run: grid point g holds the nRMSE values values[g] (the same per axis)."""
    rows = [(g, v) for g, vs in enumerate(values) for v in vs]
    n = len(rows)
    return pa.table({
        "grid_index": [g for g, _ in rows], "verdict": ["ok"] * n, "error": [""] * n,
        "param.plant.mismatch.mass": [1.0 + 0.01 * i for i in range(n)],
        **{f"nrmse_{a}": [v for _, v in rows] for a in "xyz"},
        "max_tilt_deg": [1.0 + i for i in range(n)]})


def test_the_examples_run():
    assert doctest.testmod(report).failed == 0


def test_one_run_per_grid_point_draws_a_visible_step():
    fig = report.cdf_figure(table([[1.3], [0.4]]), {0: "N=10", 1: "N=20"})
    for ax in fig.axes[:3]:
        assert len(ax.lines) == 2
        for line in ax.lines:
            xy = line.get_xydata()
            assert len(xy) == 2 and xy[0, 1] == 0.0 and xy[-1, 1] == 1.0
            lo, hi = ax.get_xlim()
            assert lo < xy[0, 0] < hi
    plt.close(fig)


def _overlaps(fig, ax) -> list[tuple[str, str]]:
    fig.canvas.draw()
    labels = [t for t in ax.get_xticklabels() + ax.get_xticklabels(minor=True)
              if t.get_visible() and t.get_text()]
    boxes = [t.get_window_extent() for t in labels]
    return [(labels[i].get_text(), labels[j].get_text()) for i in range(len(boxes))
            for j in range(i + 1, len(boxes)) if boxes[i].overlaps(boxes[j])]


@pytest.mark.parametrize("values", [
    [0.81, 0.93, 1.42], [1.01, 1.02, 1.03], [0.84, 0.85, 0.9], [2.5], [0.012, 3.0, 66.5],
    [1e-4, 1e3, 5e7],
    [0.3, 0.9, 2.2, 7.0, 30.0]])
def test_log_axis_labels_never_overlap_in_a_report_panel(values):
    fig = report.cdf_figure(table([values]), {0: "all runs"})
    for ax in fig.axes[:3]:
        assert ax.get_xscale() == "log"
        shown = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
        assert 1 <= len(shown) <= 6, shown
        assert _overlaps(fig, ax) == []
    plt.close(fig)


def test_three_runs_do_not_give_p_zero():
    rho, p = report.rank_correlation(np.array([1.0, 2.0, 3.0]), np.array([3.0, 5.0, 9.0]))
    assert rho == 1.0 and p == pytest.approx(1 / 3)
    rows = report.sensitivity(table([[0.5, 0.7, 0.9]]))
    assert rows and all(r["n"] == 3 and r["p"] >= 1 / 3 - 1e-12 for r in rows)


def test_large_samples_keep_the_t_approximation():
    from scipy.stats import spearmanr

    rng = np.random.default_rng(1)
    x, y = rng.normal(size=30), rng.normal(size=30)
    assert report.rank_correlation(x, y) == pytest.approx(
        (spearmanr(x, y).statistic, spearmanr(x, y).pvalue))


def test_an_empty_sensitivity_table_names_the_random_parameters():
    one_each = table([[1.0], [2.0]])
    campaign = SimpleNamespace(random={"plant.mismatch.mass": {}, "plant.mismatch.inertia": {}})
    text = report._no_sensitivity(one_each, campaign)
    assert "plant.mismatch.inertia, plant.mismatch.mass" in text and "has is 1" in text
    assert "No random parameters" in report._no_sensitivity(one_each, SimpleNamespace(random={}))


def test_the_exact_p_value_is_scipys_permutation_test_and_cheap_at_eight_runs():
    import time

    from scipy.stats import permutation_test, spearmanr

    rng = np.random.default_rng(3)
    x, y = rng.random(4), rng.random(4)
    exact = permutation_test((x, y), lambda a, b: spearmanr(a, b).statistic,
                             permutation_type="pairings", n_resamples=np.inf).pvalue
    assert report.rank_correlation(x, y)[1] == pytest.approx(exact)
    started = time.process_time()
    rho, p = report.rank_correlation(rng.random(report.EXACT_UP_TO), rng.random(8))
    assert 0 < p <= 1 and time.process_time() - started < 2.0
