"""Tests of quad_mpc.trajectories: paper formulas, derivatives, holds, sampling, specs."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_mpc.trajectories import (
    Circle, ComplexHelix, FigureEight, Helix, Hover, Lissajous, SampledTrajectory, Setpoint,
    SetpointSequence, TRAJECTORY_TYPES, Trajectory, Waypoints, check_limits, make_trajectory)
from quad_sim.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "config" / "waypoints_example.yaml"
RNG = np.random.default_rng(20240601)

WPS = [{"t": 0.0, "position": [0.0, 0.0, -1.0], "yaw": 0.0},
       {"t": 3.0, "position": [1.0, 0.5, -2.0], "yaw": 0.5},
       {"t": 7.0, "position": [2.0, -1.0, -2.5], "yaw": 3.0},
       {"t": 8.5, "position": [0.5, 0.0, -1.5], "yaw": -3.0},   # wraps: unwrapped to ~3.28
       {"t": 12.0, "position": [0.0, 0.0, -1.0], "yaw": -2.5}]


def analytic_cases() -> list[Trajectory]:
    """One instance per analytic type, with non-default parameters where they exist."""
    return [
        Circle(radius=1.5, omega=0.3, center=(1.0, -2.0), altitude=3.0, phase=0.4, t0=2.0),
        Helix(radius=0.7, omega=-0.2, center=(0.5, 0.5), altitude=1.0, climb_rate=0.5,
              t0=1.0),
        ComplexHelix(radius=2.0, omega=0.15, phase=0.3, climb_rate=0.2),
        FigureEight(size=2.0, omega=0.25, center=(1.0, 1.0), altitude=2.0),
        Lissajous(amplitude=(1.0, 0.5, 0.3), omega=(0.2, 0.3, 0.1), phase=(0.1, 0.2, 0.3)),
        SetpointSequence(times=(0.0, 2.0, 6.0), positions=((0, 0, -1), (1, 2, -3), (0, 1, -2)),
                         yaws=(0.0, 1.0, -0.5), transition=3.0),
        Waypoints.from_mapping({"waypoints": WPS}),
        Waypoints.from_mapping({"waypoints": WPS, "interpolation": "cubic", "t0": 1.5}),
    ]


def active_times(tr: Trajectory, n: int = 40) -> np.ndarray:
    """Random times well inside the active interval (away from holds)."""
    end = tr.t0 + (tr.duration if math.isfinite(tr.duration) else 60.0)
    return RNG.uniform(tr.t0 + 0.05, end - 0.05, n)


# ---------------------------------------------------------------------------- paper section 4
def test_paper_trajectories_match_their_formulas():
    t = RNG.uniform(0.0, 300.0, 200)
    circle = make_trajectory({"type": "circle"}).sample_many(t).position
    np.testing.assert_allclose(circle[:, 0], np.sin(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(circle[:, 1], np.cos(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(circle[:, 2], -4.0, rtol=0, atol=1e-12)

    helix = make_trajectory({"type": "helix"}).sample_many(t).position
    np.testing.assert_allclose(helix[:, 0], np.sin(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(helix[:, 1], np.cos(0.1 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(helix[:, 2], -0.3 * t, rtol=0, atol=1e-12)

    ch = make_trajectory({"type": "complex_helix"}).sample_many(t).position
    c, s = np.cos(0.05 * t), np.sin(0.05 * t)
    np.testing.assert_allclose(ch[:, 0], c - c ** 3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ch[:, 1], s - s ** 3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ch[:, 2], -0.3 * t, rtol=0, atol=1e-12)

    step = make_trajectory({"type": "setpoint"}).sample_many(t)
    np.testing.assert_array_equal(step.position, np.tile([3.0, 2.0, -5.0], (t.size, 1)))
    np.testing.assert_array_equal(step.velocity, 0.0)
    for name in ("circle", "helix", "complex_helix", "setpoint"):
        samples = make_trajectory({"type": name}).sample_many(t)
        np.testing.assert_array_equal(samples.yaw, 0.0)
        np.testing.assert_array_equal(samples.yaw_rate, 0.0)


def test_periods():
    assert Circle().period == pytest.approx(2 * math.pi / 0.1)
    assert Helix().period == pytest.approx(2 * math.pi / 0.1)
    assert ComplexHelix().period == pytest.approx(2 * math.pi / 0.05)
    assert FigureEight(omega=0.5).period == pytest.approx(2 * math.pi / 0.5)
    assert Setpoint().period is None
    # wx : wy = 2 : 3 -> common period 2 pi * 2 / 0.2 (wz unused: amplitude 0).
    assert Lissajous(amplitude=(1, 1, 0), omega=(0.2, 0.3, 0.7)).period == \
        pytest.approx(2 * math.pi * 2 / 0.2)
    assert Lissajous(omega=(0.1, 0.1 * math.sqrt(2), 0.0)).period is None
    for tr in (Circle(), ComplexHelix(), FigureEight()):
        a, b = tr.sample(3.0).position, tr.sample(3.0 + tr.period).position
        np.testing.assert_allclose(a[:2], b[:2], atol=1e-12)   # horizontal motion repeats


# ---------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("tr", analytic_cases(), ids=lambda tr: tr.name)
def test_derivatives_match_finite_differences(tr):
    t = active_times(tr)
    h = 1e-4
    m, p = tr.sample_many(t - h), tr.sample_many(t + h)
    s = tr.sample_many(t)
    np.testing.assert_allclose(s.velocity, (p.position - m.position) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.acceleration, (p.velocity - m.velocity) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.yaw_rate, (p.yaw - m.yaw) / (2 * h), atol=1e-6)
    # Second derivative of position directly, to catch a consistent error in velocity too.
    fd2 = (p.position - 2 * s.position + m.position) / h ** 2
    np.testing.assert_allclose(s.acceleration, fd2, atol=1e-4)


@pytest.mark.parametrize("tr", analytic_cases(), ids=lambda tr: tr.name)
def test_sample_and_sample_many_agree(tr):
    t = np.concatenate([active_times(tr, 15), [tr.t0 - 1.0, tr.t0, tr.t0 + 1e3]])
    many = tr.sample_many(t)
    for k, tk in enumerate(t):
        one = tr.sample(float(tk))
        assert np.array_equal(one.position, many.position[k])
        assert np.array_equal(one.velocity, many.velocity[k])
        assert np.array_equal(one.acceleration, many.acceleration[k])
        assert one.yaw == many.yaw[k] and one.yaw_rate == many.yaw_rate[k]
    assert len(many) == t.size
    x = many.state_reference()
    assert x.shape == (t.size, 12)
    np.testing.assert_array_equal(x[:, 3:6], many.velocity)


@pytest.mark.parametrize("tr", analytic_cases(), ids=lambda tr: tr.name)
def test_hold_before_start_and_after_end(tr):
    before = tr.sample(tr.t0 - 5.0)
    start = tr.sample(tr.t0 + (tr._window()[0]))
    np.testing.assert_array_equal(before.position, start.position)
    assert before.yaw == start.yaw
    np.testing.assert_array_equal(before.velocity, 0.0)
    np.testing.assert_array_equal(before.acceleration, 0.0)
    assert before.yaw_rate == 0.0
    if math.isfinite(tr.duration):
        end = tr.sample(tr.t0 + tr.duration)
        late = tr.sample(tr.t0 + tr.duration + 7.0)
        np.testing.assert_array_equal(late.position, end.position)
        np.testing.assert_array_equal(late.velocity, 0.0)
        assert late.yaw_rate == 0.0


def test_time_shift():
    a, b = Circle(), Circle(t0=10.0)
    np.testing.assert_array_equal(b.sample(13.0).position, a.sample(3.0).position)
    np.testing.assert_array_equal(b.sample(4.0).position, a.sample(0.0).position)
    np.testing.assert_array_equal(b.sample(4.0).velocity, 0.0)
    assert np.linalg.norm(b.sample(10.0).velocity) == pytest.approx(0.1)


def test_finite_duration_holds_end():
    tr = Helix(duration=20.0)
    np.testing.assert_array_equal(tr.sample(50.0).position, tr.sample(20.0).position)
    np.testing.assert_array_equal(tr.sample(50.0).velocity, 0.0)
    assert tr.sample(20.0).velocity[2] == -0.3


# ---------------------------------------------------------------------------- waypoints
@pytest.mark.parametrize("interp", ["quintic", "cubic"])
def test_waypoints_pass_through_and_are_c2(interp):
    tr = make_trajectory({"type": "waypoints", "waypoints": WPS, "interpolation": interp})
    times = np.array([w["t"] for w in WPS])
    s = tr.sample_many(times)
    np.testing.assert_array_equal(s.position, np.array([w["position"] for w in WPS]))
    np.testing.assert_allclose(np.mod(s.yaw - [w["yaw"] for w in WPS] + np.pi, 2 * np.pi),
                               np.pi, atol=1e-12)
    # Interior joins: left and right limits of velocity and acceleration agree.
    eps = 1e-7
    left, right = tr.sample_many(times[1:-1] - eps), tr.sample_many(times[1:-1] + eps)
    np.testing.assert_allclose(left.velocity, right.velocity, atol=1e-5)
    np.testing.assert_allclose(left.acceleration, right.acceleration, atol=1e-5)
    np.testing.assert_allclose(left.yaw_rate, right.yaw_rate, atol=1e-5)
    # Yaw is continuous through the -pi/pi wrap between waypoints 2 and 3.
    yaw = tr.sample_many(np.linspace(7.0, 8.5, 301)).yaw
    assert np.max(np.abs(np.diff(yaw))) < 0.01
    # Zero end velocity for both; zero end acceleration too for the quintic.
    ends = tr.sample_many(times[[0, -1]])
    np.testing.assert_allclose(ends.velocity, 0.0, atol=1e-12)
    if interp == "quintic":
        np.testing.assert_allclose(ends.acceleration, 0.0, atol=1e-12)


def test_waypoint_file_and_base_dir(tmp_path):
    from_file = make_trajectory({"type": "waypoints", "file": str(EXAMPLE)})
    rel = make_trajectory({"type": "waypoints", "file": EXAMPLE.name}, base_dir=EXAMPLE.parent)
    assert from_file == rel
    assert from_file.duration == 24.0
    assert check_limits(from_file, v_max=1.0, a_max=1.0, dt=0.05) == []
    # A bare list is accepted too; spec keys override the file's.
    f = tmp_path / "list.yaml"
    f.write_text(yaml.safe_dump(WPS))
    tr = make_trajectory({"type": "waypoints", "file": str(f), "interpolation": "cubic"})
    assert tr.interpolation == "cubic" and len(tr.times) == len(WPS)


def test_setpoint_sequence_piecewise_constant():
    tr = make_trajectory({"type": "setpoints", "setpoints": [
        {"t": 0.0, "position": [0, 0, -1]}, {"t": 5.0, "position": [1, 2, -3], }]})
    np.testing.assert_array_equal(tr.sample(4.999).position, [0, 0, -1])
    np.testing.assert_array_equal(tr.sample(5.0).position, [1, 2, -3])
    np.testing.assert_array_equal(tr.sample(100.0).position, [1, 2, -3])
    np.testing.assert_array_equal(tr.sample(5.0).velocity, 0.0)
    smooth = SetpointSequence(times=(0.0, 5.0), positions=((0, 0, -1), (1, 2, -3)),
                              transition=2.0)
    np.testing.assert_allclose(smooth.sample(6.0).position, [0.5, 1.0, -2.0], atol=1e-15)
    np.testing.assert_array_equal(smooth.sample(7.0).position, [1, 2, -3])
    assert smooth.duration == 7.0


# ---------------------------------------------------------------------------- sampled
def test_discretize_grid_and_exactness():
    tr = Circle(t0=1.0)
    d = tr.discretize(0.25, duration=10.0)
    assert len(d) == 41 and d.duration == 10.0
    k = np.arange(41)
    np.testing.assert_array_equal(d.times, 1.0 + k * 0.25)
    s = d.sample_many(d.times)
    ref = tr.sample_many(1.0 + k * 0.25)
    # Bit-identical on the grid: to the stored arrays and to the analytic trajectory.
    assert np.array_equal(s.position, d.positions) and np.array_equal(s.position, ref.position)
    assert np.array_equal(s.velocity, ref.velocity)
    assert np.array_equal(s.yaw, ref.yaw)
    for j in (0, 7, 40):
        assert np.array_equal(d.sample(1.0 + j * 0.25).position, ref.position[j])
        # Within the snap tolerance (1 ns) -> still the exact grid row.
        assert np.array_equal(d.sample(1.0 + j * 0.25 + 1e-12).position, ref.position[j])
    # A duration that is not a multiple of dt is covered by one more point.
    assert len(tr.discretize(0.25, duration=10.1)) == 42
    with pytest.raises(ConfigError, match="infinite duration"):
        tr.discretize(0.25)
    with pytest.raises(ConfigError):
        tr.discretize(0.0, duration=1.0)


def test_sampled_interpolates_and_holds():
    pos = np.array([[0.0, 0.0, -1.0], [1.0, 2.0, -1.0], [3.0, 2.0, -2.0]])
    d = SampledTrajectory(2.0, 0.5, pos, [0.0, 3.0, -3.0])
    mid = d.sample(2.25)
    np.testing.assert_allclose(mid.position, [0.5, 1.0, -1.0], atol=1e-15)
    # Velocity by finite differences: one-sided at the ends, central inside.
    np.testing.assert_allclose(d.velocities, [[2, 4, 0], [3, 2, -1], [4, 0, -2]])
    # Yaw goes the short way from 3.0 to -3.0 (through pi), not through 0.
    y = d.sample(2.75).yaw
    assert abs(y - (3.0 + 0.5 * (2 * math.pi - 6.0))) < 1e-12
    after = d.sample(10.0)
    np.testing.assert_array_equal(after.position, pos[-1])
    np.testing.assert_array_equal(after.velocity, 0.0)
    assert after.yaw == -3.0 and after.yaw_rate == 0.0
    before = d.sample(0.0)
    np.testing.assert_array_equal(before.position, pos[0])
    np.testing.assert_array_equal(before.velocity, 0.0)
    # At the last grid point itself the stored (non-zero) velocity is returned.
    np.testing.assert_array_equal(d.sample(3.0).velocity, d.velocities[-1])
    single = SampledTrajectory(0.0, 0.1, pos[:1], [0.2])
    np.testing.assert_array_equal(single.sample(5.0).position, pos[0])
    assert single.sample(5.0).yaw == 0.2


def test_sampled_round_trip_and_validation():
    d = Helix().discretize(0.1, duration=3.0)
    d2 = make_trajectory(yaml.safe_load(yaml.safe_dump(d.to_spec())))
    assert isinstance(d2, SampledTrajectory)
    t = np.linspace(-1.0, 4.0, 77)
    a, b = d.sample_many(t), d2.sample_many(t)
    for field in ("position", "velocity", "acceleration", "yaw", "yaw_rate"):
        assert np.array_equal(getattr(a, field), getattr(b, field))
    with pytest.raises(ConfigError, match=r"\(n, 3\)"):
        SampledTrajectory(0.0, 0.1, np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ConfigError, match="yaws"):
        SampledTrajectory(0.0, 0.1, np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        SampledTrajectory(0.0, 0.1, [[0, 0, np.nan]], [0.0])
    with pytest.raises(ConfigError, match="rows"):
        SampledTrajectory(0.0, 0.1, np.zeros((4, 3)), np.zeros(4), velocities=np.zeros((3, 3)))


# ---------------------------------------------------------------------------- specs
@pytest.mark.parametrize("tr", analytic_cases() + [Setpoint(position=(1, 2, -3), yaw=0.3),
                                                    Hover(position=(0, 0, -2), t0=1.0)],
                         ids=lambda tr: tr.name)
def test_spec_round_trip_through_yaml(tr):
    spec = tr.to_spec()
    assert spec["type"] in TRAJECTORY_TYPES
    back = make_trajectory(yaml.safe_load(yaml.safe_dump(spec)))
    assert type(back) is type(tr) and back == tr
    t = active_times(tr, 10)
    assert np.array_equal(back.sample_many(t).position, tr.sample_many(t).position)


def test_spec_examples():
    hover = make_trajectory({"type": "hover"})
    assert isinstance(hover, Hover)
    np.testing.assert_array_equal(hover.sample(12.0).position, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(hover.sample(12.0).velocity, 0.0)
    c = make_trajectory({"type": "circle", "radius": 2.0, "omega": 0.2, "altitude": 3.0,
                         "center": [1, 1], "duration": None})
    assert c.radius == 2.0 and c.center == (1.0, 1.0) and math.isinf(c.duration)
    assert make_trajectory(c) is c


@pytest.mark.parametrize("spec, match", [
    ({"type": "spiral"}, r"unknown trajectory type 'spiral'; known types: \['circle'"),
    ({"radius": 1.0}, "lacks 'type'"),
    ({"type": "circle", "radius": 1.0, "raduis": 2.0}, r"unknown key\(s\) \['raduis'\]"),
    ({"type": "circle", "radius": float("nan")}, "radius must be finite"),
    ({"type": "circle", "radius": -1.0}, "radius must be >= 0"),
    ({"type": "circle", "center": [0, 0, 0]}, "center must have 2 elements"),
    ({"type": "helix", "omega": "fast"}, "omega must be a number"),
    ({"type": "setpoint", "position": [1, 2]}, "position must have 3 elements"),
    ({"type": "circle", "duration": 0.0}, "duration must be > 0"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0]},
                                         {"t": 0, "position": [1, 0, 0]}]},
     "strictly increasing"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0]}]}, "at least 2"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0], "yaw": 0},
                                         {"t": 1, "position": [1, 0, 0]}]}, "every entry"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "pos": [0, 0, 0]}]}, "unknown key"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, np.inf]},
                                         {"t": 1, "position": [1, 0, 0]}]}, "finite"),
    ({"type": "waypoints", "waypoints": [{"t": 0, "position": [0, 0, 0]},
                                         {"t": 1, "position": [1, 0, 0]}],
      "interpolation": "linear"}, "interpolation must be one of"),
    ({"type": "waypoints"}, "exactly one of 'file'"),
    ({"type": "waypoints", "file": "/nonexistent/wp.yaml"}, "cannot read waypoint file"),
    ({"type": "setpoints", "transition": 5.0, "setpoints": [
        {"t": 0, "position": [0, 0, 0]}, {"t": 1, "position": [1, 0, 0]},
        {"t": 3, "position": [1, 1, 0]}]}, "transition 5.0 s is longer"),
    ({"type": "lissajous", "omega": [0.1, 0.2]}, "omega must have 3 elements"),
])
def test_config_errors(spec, match):
    with pytest.raises(ConfigError, match=match):
        make_trajectory(spec)


def test_sample_rejects_bad_times():
    with pytest.raises(ConfigError):
        Circle().sample(float("nan"))
    with pytest.raises(ConfigError):
        Circle().sample_many(np.zeros((2, 2)))


# ---------------------------------------------------------------------------- limits
def test_check_limits_modes():
    tr = Circle(radius=2.0, omega=0.5)          # |v| = 1 m/s, |a| = 0.5 m/s^2
    assert check_limits(tr, 1.0, 0.5, 0.1, duration=20.0) == []   # exactly at the limits
    found = check_limits(tr, 0.8, 0.6, 0.1, duration=20.0)
    assert [(v.quantity, v.axis) for v in found] == [("velocity", "norm")]
    assert found[0].max_value == pytest.approx(1.0) and found[0].fraction == 1.0
    per_axis = check_limits(Helix(), [1.0, 1.0, 0.2], None, 0.5, duration=10.0)
    assert [(v.quantity, v.axis) for v in per_axis] == [("velocity", "z")]
    assert per_axis[0].max_value == pytest.approx(0.3)
    with pytest.raises(ConfigError, match="exceeds the vehicle limits"):
        check_limits(tr, 0.8, None, 0.1, mode="refuse", duration=20.0)
    with pytest.raises(ConfigError, match="mode"):
        check_limits(tr, 0.8, None, 0.1, mode="ignore", duration=20.0)
    with pytest.raises(ConfigError, match="infinite duration"):
        check_limits(tr, 0.8, None, 0.1)
