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


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions save (they keep no pyplot state to look at)."""
    import quad_mpc.plots as plots

    saved = []
    real = plots._save

    def keep(fig, path):
        saved.append(fig)
        return real(fig, path)

    monkeypatch.setattr(plots, "_save", keep)
    return saved


def test_a_helix_climbing_far_more_than_its_circle_is_not_a_vertical_line(run, tmp_path,
                                                                          figures):
    _, pos, ref, _ = run
    plot_trajectory_3d(pos, ref, tmp_path / "helix.png")
    ax = figures[-1].axes[0]
    (x0, x1), (y0, y1), (z0, z1) = ax.get_xlim(), ax.get_ylim(), ax.get_zlim()
    assert x1 - x0 == pytest.approx(y1 - y0)            # a circle stays round
    climb = np.ptp(-ref[:, 2])
    assert climb > 3 * np.ptp(ref[:, 0])               # the helix of the paper: tall
    assert z1 - z0 == pytest.approx(climb * 1.05, rel=0.05)   # altitude on its own scale
    assert "altitude compressed" in ax.get_title()
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels.index("reference") > labels.index("actual")   # drawn over the flight


def test_a_flat_circle_keeps_one_scale_on_all_three_axes(tmp_path, figures):
    t = np.linspace(0, 2 * np.pi, 200)
    circle = np.c_[np.cos(t), np.sin(t), -4.0 + 1e-5 * np.sin(5 * t)]
    plot_trajectory_3d(circle, circle, tmp_path / "circle.png")
    ax = figures[-1].axes[0]
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    assert spans == pytest.approx([spans[0]] * 3)
    assert "equal scales on x, y and altitude" in ax.get_title()


def test_a_hold_at_constant_altitude_has_plain_tick_labels(tmp_path, figures):
    t = np.arange(0.0, 10.0, 0.1)
    pos = np.c_[np.cos(t), np.sin(t), -3.9999 + 1e-5 * np.sin(t)]
    plot_tracking(t, pos, pos, tmp_path / "tracking.png")
    fig = figures[-1]
    fig.canvas.draw()
    z_panel = fig.axes[4]                               # rows x, y, z; left column
    assert z_panel.get_ylabel().startswith("z [m]")
    assert z_panel.yaxis.get_offset_text().get_text() == ""
    assert np.ptp(z_panel.get_ylim()) >= 0.1


def test_the_u_norm_panel_says_its_unit_and_definition(run, tmp_path, figures):
    t, _, _, u = run
    plot_controls(t, u, np.zeros(4), np.full(4, np.inf), tmp_path / "c.png")
    panel = figures[-1].axes[4]
    assert panel.get_ylabel() == "u_norm [N, N m]"
    assert "sqrt(u1² + u2² + u3² + u4²)" in panel.get_title(loc="left")
