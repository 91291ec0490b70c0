"""Tests of quad_mpc.plots: each function writes a real, non-trivial PNG file."""

import numpy as np
import pytest

from quad_mpc.plots import (plot_controls, plot_solve_times, plot_sweep, plot_trajectory_3d,
                            plot_tracking)
from quad_mpc.trajectories import Helix
from quad_sim.errors import ConfigError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_BYTES = 10_000


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > MIN_BYTES, f"{path.name} is only {len(data)} bytes"


@pytest.fixture(scope="module")
def run():
    t = np.arange(0.0, 60.0, 0.25)
    ref = Helix().sample_many(t).position
    rng = np.random.default_rng(1)
    pos = ref + 0.05 * np.sin(0.3 * t)[:, None] + 0.01 * rng.standard_normal(ref.shape)
    u = np.column_stack([6.4 + np.sin(t), 0.5 * np.cos(t), 0.3 * np.sin(2 * t), 0.01 * t])
    return t, pos, ref, u


def test_trajectory_3d(run, tmp_path):
    _, pos, ref, _ = run
    out = plot_trajectory_3d(pos, ref, tmp_path / "sub" / "traj3d.png", title="helix")
    assert out == tmp_path / "sub" / "traj3d.png"
    assert_png(out)
    assert_png(plot_trajectory_3d(pos, None, tmp_path / "noref.png"))


def test_tracking(run, tmp_path):
    t, pos, ref, _ = run
    assert_png(plot_tracking(t, pos, ref, tmp_path / "tracking.png", title="helix"))


def test_controls(run, tmp_path):
    t, _, _, u = run
    lower = np.array([0.0, -22.5, -22.5, -1.08])
    upper = np.array([90.0, 22.5, 22.5, np.inf])
    assert_png(plot_controls(t, u, lower, upper, tmp_path / "controls.png"))
    assert_png(plot_controls(t, u, lower, upper, tmp_path / "c4.png", show_norm=False))


def test_solve_times(tmp_path):
    st = np.random.default_rng(2).gamma(4.0, 0.5e-3, 2000)
    assert_png(plot_solve_times(st, tmp_path / "solve.png", budget=0.01))


def test_sweep(tmp_path):
    n = np.array([5, 10, 20, 30, 40])
    single = {"x": [1.0, 2.0, 3.0, 3.5, 4.0], "y": [1.1, 2.1, None, 3.6, 4.1],
              "z": np.array([0.5, 0.7, 0.9, 1.0, np.nan])}
    assert_png(plot_sweep(n, single, tmp_path / "sweep.png", xlabel="N",
                          ylabel="settling time [s]"))
    panels = {"settling time [s]": single, "overshoot [%]": {"x": [9, 7, 5, 4, 3]}}
    assert_png(plot_sweep(n, panels, tmp_path / "sweep2.png", xlabel="N", logx=True))


def test_plot_bad_input(run, tmp_path):
    t, pos, ref, _ = run
    with pytest.raises(ConfigError, match=".png"):
        plot_tracking(t, pos, ref, tmp_path / "tracking.pdf")
    with pytest.raises(ConfigError, match="NaN"):
        plot_trajectory_3d(np.full((3, 3), np.nan), None, tmp_path / "x.png")
    with pytest.raises(ConfigError, match="samples"):
        plot_tracking(t[:-1], pos, ref, tmp_path / "x.png")
    with pytest.raises(ConfigError, match="samples"):
        plot_sweep([1, 2, 3], {"x": [1, 2]}, tmp_path / "x.png", xlabel="N")
    with pytest.raises(ConfigError, match="empty"):
        plot_solve_times([], tmp_path / "x.png")
