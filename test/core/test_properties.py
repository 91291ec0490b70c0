"""Property-based tests (hypothesis) of the core's failure contract (issue 8, campaign 1).

Two properties, checked over generated inputs:

1. Bad input -- non-finite, huge or wrongly shaped states, measurements and reference samples,
   crazy reference grids, parameter mappings with wrong types or out-of-range values -- makes
   the core raise a :class:`quad_sim.errors.QuadError` subclass (normally ConfigError) and
   nothing else: no TypeError, IndexError, OverflowError, LinAlgError ...
2. Every command the controller returns, for any input it accepts (in particular valid but
   extreme ones: far positions, large velocities and rates, tilts up to just below pi/2), is
   finite and inside ``VehicleParams().input_bounds()``.

Sizes: the CI share is ~500 examples in total; ``QUAD_PROPERTY_EXAMPLES=N`` scales every test
so that the module runs about N examples (``bench/reliability.py --full`` uses 10,000 and
prints the counts kept in :data:`COUNTS`).
"""

from __future__ import annotations

import collections
import math
import os
import random
import signal
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quad_mpc.estimator import EstimatorConfig, KalmanEstimator
from quad_mpc.linearization import hover_model
from quad_mpc.mpc import MpcConfig, MpcController
from quad_mpc.pipeline import ControlPipeline
from quad_mpc.scenario import Scenario
from quad_mpc.trajectories import SampledTrajectory, make_trajectory
from quad_sim.errors import QuadError
from quad_sim.params import VehicleParams
from quad_sim.state import NX

#: Examples of the whole module: the CI share, or QUAD_PROPERTY_EXAMPLES for the full campaign.
TOTAL_EXAMPLES = int(os.environ.get("QUAD_PROPERTY_EXAMPLES", "500"))

#: What the examples did, for bench/reliability.py: "examples", "rejected" (a QuadError was
#: raised, as allowed), "accepted", "commands" (commands checked finite and in bounds), plus
#: one "examples:<test>" entry per test.
COUNTS: collections.Counter = collections.Counter()

VEHICLE = VehicleParams()
LOWER, UPPER = VEHICLE.input_bounds()
MEASURED = (0, 1, 2, 6, 7, 8)
HALF_PI = math.pi / 2
#: Largest horizon a generated (accepted) configuration is built with: bigger ones are valid
#: but only cost time here.
MAX_BUILT_HORIZON = 60


def share(fraction: float) -> settings:
    """Settings running ``fraction`` of the module's examples in this test."""
    return settings(max_examples=max(5, round(TOTAL_EXAMPLES * fraction)), deadline=None,
                    database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


def counted(name: str) -> None:
    COUNTS["examples"] += 1
    COUNTS[f"examples:{name}"] += 1


def min_accepted(name: str, share: float):
    """Run the hypothesis test and then require that at least ``share`` of its generated
    inputs were accepted (``accepted(name)``): a strategy that only produces refusals would
    pass every assertion without testing the accepted path at all."""
    def wrap(hypothesis_test):
        def test():
            examples, ok = COUNTS[f"examples:{name}"], COUNTS[f"accepted:{name}"]
            hypothesis_test()
            examples, ok = COUNTS[f"examples:{name}"] - examples, COUNTS[f"accepted:{name}"] - ok
            assert examples > 0 and ok >= share * examples, (
                f"{name}: {ok} of {examples} generated inputs accepted, need >= {share:.0%}")
        # Not functools.wraps: pytest would follow __wrapped__ and ask for a ``data`` fixture.
        test.__name__, test.__doc__ = hypothesis_test.__name__, hypothesis_test.__doc__
        return test
    return wrap


def accepted(name: str) -> None:
    COUNTS[f"accepted:{name}"] += 1


def core_call(fn, *args, **kwargs):
    """Call ``fn``; a QuadError is an allowed outcome (returns None), anything else escapes."""
    try:
        out = fn(*args, **kwargs)
    except QuadError as exc:
        assert str(exc), "a QuadError must say what was wrong"
        COUNTS["rejected"] += 1
        return None
    COUNTS["accepted"] += 1
    return out


def check_command(u, lower=LOWER, upper=UPPER) -> None:
    """The command contract: shape (4,), finite, inside the input bounds."""
    u = np.asarray(u)
    assert u.shape == (4,), u.shape
    assert np.all(np.isfinite(u)), f"non-finite command {u}"
    assert np.all(u >= lower) and np.all(u <= upper), f"command {u} outside [{lower}, {upper}]"
    COUNTS["commands"] += 1


# ---------------------------------------------------------------------------- strategies
small = st.floats(-10.0, 10.0, allow_nan=False)
nasty = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1.7e308, -1.7e308,
                         1e154, 5e-324])
# Extreme but valid: far positions, large velocities/rates, tilt just below pi/2, any yaw.
far = st.floats(-1e5, 1e5, allow_nan=False)
fast = st.floats(-100.0, 100.0, allow_nan=False)
tilt = st.floats(-HALF_PI + 1e-3, HALF_PI - 1e-3, allow_nan=False)
any_yaw = st.floats(-1e3, 1e3, allow_nan=False)
spin = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def extreme_states(draw) -> np.ndarray:
    return np.array([draw(far), draw(far), draw(far), draw(fast), draw(fast), draw(fast),
                     draw(tilt), draw(tilt), draw(any_yaw), draw(spin), draw(spin), draw(spin)])


@st.composite
def poisoned(draw, size: int) -> np.ndarray:
    """A vector of ``size`` plausible values with 1..3 entries made non-finite or huge."""
    v = np.array(draw(st.lists(small, min_size=size, max_size=size)), dtype=float)
    for _ in range(draw(st.integers(1, min(3, size)))):
        v[draw(st.integers(0, size - 1))] = draw(nasty)
    return v


def wrong_shapes(size: int):
    shapes = st.sampled_from([(), (0,), (size - 1,), (size + 1,), (2 * size,), (size, 1),
                              (1, size), (2, size), (size, size)])
    return shapes.flatmap(lambda s: st.just(np.full(s, 0.5)))


def bad_vectors(size: int):
    """NaN/Inf/huge entries and wrong shapes (numeric arrays and lists)."""
    return st.one_of(poisoned(size), wrong_shapes(size),
                     st.lists(small, max_size=2 * size + 2).filter(lambda v: len(v) != size),
                     st.sampled_from([None, [None] * size, [1.0] * (size - 1) + ["nan"]]))


def junk(size: int):
    """Things that are not numeric arrays at all (a caller's type error)."""
    return st.sampled_from(["", "x" * size, [[1.0, 2.0], [3.0]], {"x": 1.0}, object(),
                            [1.0] * (size - 1) + [[1.0]], [1.0] * (size - 1) + ["one"],
                            b"\x00" * size])


def reference_arrays(n: int):
    return st.tuples(st.lists(st.tuples(far, far, far), min_size=n, max_size=n),
                     st.lists(any_yaw, min_size=n, max_size=n))


@st.composite
def extreme_references(draw):
    """None, or a valid sampled reference with extreme (finite) samples and grid."""
    kind = draw(st.sampled_from(["none", "sampled", "setpoint"]))
    if kind == "none":
        return None
    if kind == "setpoint":
        return make_trajectory({"type": "setpoint",
                                "position": [draw(far), draw(far), draw(far)],
                                "yaw": draw(any_yaw)})
    n = draw(st.integers(1, 8))
    pos, yaw = draw(reference_arrays(n))
    dt = draw(st.sampled_from([1e-9, 1e-6, 1e-3, 0.01, 0.02, 0.5, 10.0, 1e6, 1e12]))
    t0 = draw(st.floats(-1e6, 1e6, allow_nan=False))
    return core_call(SampledTrajectory, t0, dt, pos, yaw)


class DuckReference:
    """A reference object whose ``sample_many`` returns whatever it is given."""

    def __init__(self, position, velocity, acceleration, yaw) -> None:
        self.out = SimpleNamespace(position=position, velocity=velocity,
                                   acceleration=acceleration, yaw=yaw)

    def sample_many(self, times):
        return self.out


@pytest.fixture(scope="module")
def controller() -> MpcController:
    model = hover_model(VEHICLE, MpcConfig().Ts, measured=MEASURED)
    return MpcController(model, MpcConfig(), VEHICLE)


# ---------------------------------------------------------------------------- 1. bad input
@share(0.10)
@given(x=bad_vectors(NX), t=st.one_of(small, nasty))
def test_bad_states_raise_only_quad_errors(controller, x, t):
    counted("bad_states")
    controller.reset()
    result = core_call(controller.update, t, x, None)
    if result is not None:      # e.g. one huge but finite entry: accepted, must stay safe
        check_command(result.u)


@share(0.10)
@given(data=st.data())
def test_bad_references_raise_only_quad_errors(controller, data):
    """Crazy grids and non-finite/mis-sized samples at construction; mis-shaped or non-finite
    samples from a duck-typed reference at the controller."""
    counted("bad_references")
    N = controller.config.N
    if data.draw(st.booleans(), label="construct"):
        n = data.draw(st.integers(0, 6), label="n")
        t0 = data.draw(st.one_of(small, nasty), label="t0")
        dt = data.draw(st.one_of(nasty, st.sampled_from([0.0, -0.01, -1e300, 5e-324, 1e-300,
                                                         1e300]), small), label="dt")
        pos = data.draw(st.one_of(st.lists(st.tuples(small, small, small), min_size=n,
                                           max_size=n).map(np.array),
                                  poisoned(3 * max(n, 1)).map(lambda v: v.reshape(-1, 3)),
                                  bad_vectors(3)), label="positions")
        yaw = data.draw(st.one_of(st.lists(small, min_size=n, max_size=n), bad_vectors(n or 1)),
                        label="yaws")
        vel = data.draw(st.one_of(st.none(), bad_vectors(3)), label="velocities")
        ref = core_call(SampledTrajectory, t0, dt, pos, yaw, vel)
    else:
        shapes = [(N, 3), (N, 3), (N, 3), (N,)]
        parts = []
        for k, shape in enumerate(shapes):
            good = np.zeros(shape)
            choice = data.draw(st.sampled_from(["good", "poison", "shape", "none"]),
                               label=f"part{k}")
            if choice == "poison":
                flat = good.ravel()
                flat[data.draw(st.integers(0, flat.size - 1))] = data.draw(nasty)
                good = flat.reshape(shape)
            elif choice == "shape":
                good = data.draw(wrong_shapes(shape[0]))
            elif choice == "none":
                good = None
            parts.append(good)
        ref = DuckReference(*parts)
    controller.reset()
    if ref is not None:
        t = data.draw(st.one_of(small, st.floats(-1e9, 1e9, allow_nan=False)), label="t")
        result = core_call(controller.update, t, np.zeros(NX), ref)
        if result is not None:
            check_command(result.u)


@pytest.fixture(scope="module")
def pipelines() -> tuple[ControlPipeline, ControlPipeline]:
    return tuple(ControlPipeline(VEHICLE, MpcConfig(), EstimatorConfig(), MEASURED)
                 for _ in range(2))


def pipeline_state(p: ControlPipeline) -> list:
    """Everything a refused step must leave unchanged (estimator, plan, warm start)."""
    c = p.controller
    return [p.initialized, p.u_prev.copy(), p.estimator.x_hat, p.estimator.d_hat,
            c._u_prev.copy(), c._fallback.plan_age,
            None if c._solver.solution is None else c._solver.solution.copy(),
            None if c._targets.hold is None else c._targets.hold.copy()]


@share(0.10)
@given(prefix=st.lists(st.lists(small, min_size=6, max_size=6), min_size=0, max_size=3),
       bad=bad_vectors(len(MEASURED)), after=st.lists(small, min_size=6, max_size=6))
def test_bad_measurements_are_refused_and_leave_the_pipeline_unchanged(pipelines, prefix, bad,
                                                                        after):
    counted("bad_measurements")
    ref = make_trajectory({"type": "setpoint", "position": [1.0, 2.0, -3.0]})
    pipeline = pipelines[0]
    pipeline.reset()
    for k, y in enumerate(prefix):
        pipeline.step(k * 0.02, y, ref)
    before = pipeline_state(pipeline)
    t = len(prefix) * 0.02
    out = core_call(pipeline.step, t, bad, ref)
    if out is not None:     # a huge finite value can pass the measurement check
        check_command(out.result.u)
        return
    for a, b in zip(pipeline_state(pipeline), before):
        np.testing.assert_array_equal(a, b)
    check_command(pipeline.step(t, after, ref).result.u)


@pytest.fixture(scope="module")
def estimator() -> KalmanEstimator:
    return KalmanEstimator(hover_model(VEHICLE, 0.02, measured=MEASURED), EstimatorConfig())


@share(0.05)
@given(u=st.one_of(bad_vectors(4), st.just(VEHICLE.input_bounds()[1])),
       y=st.one_of(bad_vectors(6), st.lists(small, min_size=6, max_size=6)))
def test_estimator_refuses_bad_u_or_y_and_keeps_its_estimate(estimator, u, y):
    counted("estimator_inputs")
    estimator.reset(np.zeros(NX))
    before = estimator.x_hat
    out = core_call(estimator.update, u, y)
    if out is None:
        np.testing.assert_array_equal(estimator.x_hat, before)
    else:
        assert np.all(np.isfinite(out))


@share(0.05)
@given(data=st.data())
def test_non_numeric_input_raises_config_error(controller, pipelines, estimator, data):
    """A caller passing a dict, a string or a ragged list gets a ConfigError (as for a wrong
    size), not a TypeError/ValueError from numpy."""
    counted("non_numeric")
    where = data.draw(st.sampled_from(["state", "measurement", "estimator u", "estimator y",
                                       "reference samples", "disturbance"]), label="where")
    controller.reset()
    pipelines[0].reset()
    estimator.reset(np.zeros(NX))
    if where == "state":
        result = core_call(controller.update, 0.0, data.draw(junk(NX)), None)
    elif where == "measurement":
        result = core_call(pipelines[0].step, 0.0, data.draw(junk(6)), None)
    elif where == "estimator u":
        result = core_call(estimator.update, data.draw(junk(4)), np.zeros(6))
    elif where == "estimator y":
        result = core_call(estimator.update, np.zeros(4), data.draw(junk(6)))
    elif where == "disturbance":
        result = core_call(controller.update, 0.0, np.zeros(NX), None, data.draw(junk(4)),
                           "input")
    else:
        N = controller.config.N
        parts = [np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3)), np.zeros(N)]
        parts[data.draw(st.integers(0, 3), label="which")] = data.draw(junk(N))
        result = core_call(controller.update, 0.0, np.zeros(NX), DuckReference(*parts))
    assert result is None, f"non-numeric {where} was accepted"


# ---------------------------------------------------------------------------- 2. parameters
bad_value = st.one_of(
    st.none(), st.booleans(), st.text(max_size=4), nasty,
    st.sampled_from([0, 0.0, -1, -1.0, -1e-12, 1e-300, 10**30, -10**30, 2**63, 1e308, "1.0",
                     "nan", b"\x00", [], {}, [[]], (1,), {"a": 1}]),
    st.integers(-10**6, 10**6), st.floats(-1e6, 1e6),
    st.lists(st.one_of(small, nasty, st.none(), st.text(max_size=2)), max_size=14),
    st.dictionaries(st.text(max_size=4), st.one_of(small, st.none(),
                                                   st.lists(small, max_size=3)), max_size=3))


def plausible(default):
    """Values near a valid ``default`` (same type, scaled by 0.5..2): mostly accepted, so that
    the accepted path is exercised as well as the refusals."""
    factor = st.floats(0.5, 2.0)
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(max(0, default // 2), max(1, 2 * default))
    if isinstance(default, float):
        return factor.map(lambda f: default * f)
    if isinstance(default, (list, tuple)) and all(isinstance(v, (int, float))
                                                  and not isinstance(v, bool) for v in default):
        return factor.map(lambda f: [type(v)(v * f) if isinstance(v, float) else v
                                     for v in default])
    return st.just(default)


def mutated(base: dict, keys: list[str], data, label: str) -> dict:
    """``base`` with 0..3 keys (or an unknown one) replaced by generated values: bad ones, or
    plausible ones near the default (see :func:`plausible`)."""
    out = dict(base)
    for i in range(data.draw(st.integers(0, 3), label=f"{label} changes")):
        key = data.draw(st.sampled_from(keys + ["no_such_key"]), label=f"{label} key {i}")
        value = (plausible(base[key]) if key in base and data.draw(st.booleans(),
                                                                    label=f"{label} plausible {i}")
                 else bad_value)
        out[key] = data.draw(value, label=f"{label} value {i}")
    return out


def step_and_check(pipeline: ControlPipeline, lower=LOWER, upper=UPPER, steps: int = 2) -> None:
    ref = make_trajectory({"type": "setpoint", "position": [2.0, -1.0, -3.0]})
    y = np.zeros(len(pipeline.measured))
    for k in range(steps):
        out = core_call(pipeline.step, k * pipeline.mpc_config.Ts, y, ref)
        if out is None:
            return
        check_command(out.result.u, lower, upper)


def buildable(cfg: MpcConfig) -> bool:
    if cfg.N > MAX_BUILT_HORIZON or cfg.scaling > 100:
        COUNTS["accepted but not built (too large to build here)"] += 1
        return False
    return True


@min_accepted("mpc_config", 0.1)
@share(0.12)
@given(data=st.data())
def test_mpc_config_mappings(data):
    counted("mpc_config")
    base = MpcConfig().to_dict()
    if data.draw(st.booleans(), label="horizons"):   # N < M and other horizon pairs
        base["N"] = data.draw(st.integers(-2, 40), label="N")
        base["M"] = data.draw(st.integers(-2, 45), label="M")
    mapping = mutated(base, list(base), data, "mpc")
    cfg = core_call(MpcConfig.from_mapping, mapping)
    if cfg is None:
        return
    accepted("mpc_config")
    if not buildable(cfg):
        return
    assert 1 <= cfg.M <= cfg.N
    pipeline = core_call(ControlPipeline, VEHICLE, cfg, EstimatorConfig(), MEASURED)
    if pipeline is not None:
        step_and_check(pipeline)


@min_accepted("estimator_config", 0.1)
@share(0.08)
@given(data=st.data())
def test_estimator_config_mappings(data):
    counted("estimator_config")
    base = EstimatorConfig().to_dict()
    mapping = mutated(base, list(base), data, "estimator")
    cfg = core_call(EstimatorConfig.from_mapping, mapping)
    if cfg is None:
        return
    accepted("estimator_config")
    pipeline = core_call(ControlPipeline, VEHICLE, MpcConfig(N=10, M=10), cfg, MEASURED)
    if pipeline is not None:
        step_and_check(pipeline)


vehicle_value = st.one_of(
    bad_value, st.floats(1e-6, 1e6),
    st.lists(st.one_of(st.floats(0.0, 1e6), nasty), min_size=3, max_size=3))


@min_accepted("vehicle", 0.1)
@share(0.12)
@given(data=st.data())
def test_vehicle_mappings(data):
    """Wrong or extreme vehicle parameters: refused, or a controller whose input bounds are
    finite and whose commands respect them."""
    counted("vehicle")
    base = VEHICLE.to_dict()
    mapping = dict(base)
    for i in range(data.draw(st.integers(0, 3), label="changes")):
        key = data.draw(st.sampled_from(list(base) + ["no_such_key"]), label=f"key {i}")
        value = (plausible(base[key]) if key in base and data.draw(st.booleans(),
                                                                    label=f"plausible {i}")
                 else vehicle_value)
        mapping[key] = data.draw(value, label=f"value {i}")
    vehicle = core_call(VehicleParams.from_mapping, mapping)
    if vehicle is None:
        return
    accepted("vehicle")
    bounds = core_call(vehicle.input_bounds)
    if bounds is None:
        return
    lower, upper = bounds
    assert np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)), (
        f"accepted vehicle {vehicle} has non-finite input bounds {lower}, {upper}")
    pipeline = core_call(ControlPipeline, vehicle, MpcConfig(N=10, M=10), EstimatorConfig(),
                         MEASURED)
    if pipeline is not None:
        step_and_check(pipeline, lower, upper)


SCENARIO_PATHS = {
    "": ["name", "description", "duration", "seed", "controller", "vehicle", "plant", "sensor",
         "trajectory", "reference", "timing"],
    "controller": ["preset", "mpc", "estimator"],
    "plant": ["mismatch", "dt_internal", "initial_state", "input_disturbances", "external"],
    "sensor": ["indices", "noise_std"],
    "trajectory": ["type", "position", "radius", "yaw"],
    "reference": ["dt"],
    "timing": ["output_dt"],
}
scenario_value = st.one_of(
    bad_value,
    st.sampled_from([{"kind": "constant", "value": "x"}, [{"kind": "nope"}], [5], [None],
                     [{"kind": "constant", "value": [math.nan] * 4}], ["constant"],
                     [{"kind": "gust", "force": [1, 0, 0], "t_start": 0, "duration": 0}],
                     {"type": "circle", "radius": -1}, {"type": 5}, {"type": "sampled"},
                     [0, 1, 2, 6, 7, 8, 12], [0, 0, 1, 2, 6, 7], [1.5] * 6, [-1] * 6,
                     {"preset": "../etc/passwd"}, {"N": 5, "M": 9}, {"mass": 1.2},
                     {"disturbance_model": "output"}]))


#: Valid changes to the base scenario (section, key, value), drawn as often as bad ones.
SCENARIO_VALID = [
    ("controller", "preset", "paper"), ("controller", "estimator", {"measurement_noise": 0.01}),
    ("plant", "mismatch", {"mass": 1.2}), ("plant", "dt_internal", 0.002),
    ("plant", "input_disturbances", [{"kind": "constant", "value": [0.1] * 4}]),
    ("sensor", "noise_std", [0.01] * 6), ("trajectory", "yaw", 0.5),
    ("trajectory", "position", [0.0, 2.0, -3.0]), ("reference", "dt", 0.02),
    ("timing", "output_dt", 0.01), ("", "seed", 7), ("", "duration", 0.5),
    ("", "description", "generated"),
]


@min_accepted("scenario", 0.1)
@share(0.12)
@given(data=st.data())
def test_scenario_mappings(data):
    counted("scenario")
    base = {"name": "prop", "duration": 1.0, "controller": {"preset": "fast",
                                                            "mpc": {"N": 10, "M": 10}},
            "plant": {"initial_state": [0.0] * 12}, "sensor": {"indices": list(MEASURED)},
            "trajectory": {"type": "setpoint", "position": [1.0, 0.0, -1.0]}}
    mapping = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for i in range(data.draw(st.integers(0, 3), label="changes")):
        if data.draw(st.booleans(), label=f"valid {i}"):
            section, key, value = data.draw(st.sampled_from(SCENARIO_VALID), label=f"change {i}")
        else:
            section = data.draw(st.sampled_from(sorted(SCENARIO_PATHS)), label=f"section {i}")
            key = data.draw(st.sampled_from(SCENARIO_PATHS[section] + ["no_such_key"]),
                            label=f"key {i}")
            value = data.draw(scenario_value, label=f"value {i}")
        if section == "":
            mapping[key] = value
        else:
            inner = mapping.get(section)
            mapping[section] = dict(inner) if isinstance(inner, dict) else {}
            mapping[section][key] = value
    scenario = core_call(Scenario.from_mapping, mapping)
    if scenario is None:
        return
    accepted("scenario")
    if not buildable(scenario.mpc_config()):
        return
    pipeline = core_call(scenario.build_pipeline)
    if pipeline is not None:
        step_and_check(pipeline, *scenario.vehicle.input_bounds())


# ---------------------------------------------------------------------------- 3. extreme input
@share(0.12)
@given(states=st.lists(extreme_states(), min_size=1, max_size=3), ref=extreme_references(),
       t=st.floats(-1e6, 1e6, allow_nan=False),
       d=st.lists(st.floats(-50.0, 50.0), min_size=4, max_size=4))
def test_extreme_valid_states_give_finite_bounded_commands(controller, states, ref, t, d):
    counted("extreme_states")
    controller.reset()
    for k, x in enumerate(states):
        result = core_call(controller.update, t + k * 0.02, x, ref, np.array(d), "input")
        assert result is not None, "a finite state, reference and disturbance must be accepted"
        check_command(result.u)


@share(0.05)
@given(ys=st.lists(st.tuples(far, far, far, tilt, tilt, any_yaw), min_size=1, max_size=6),
       ref=extreme_references())
def test_extreme_measurements_through_the_pipeline(pipelines, ys, ref):
    counted("extreme_measurements")
    pipeline = pipelines[0]
    pipeline.reset()
    for k, y in enumerate(ys):
        out = core_call(pipeline.step, k * 0.02, y, ref)
        if out is not None:     # the estimator may refuse a jump it cannot represent
            check_command(out.result.u)


@st.composite
def valid_mpc_configs(draw) -> MpcConfig:
    n = draw(st.integers(1, 40))
    limits = draw(st.sampled_from([{}, {"phi": [-0.5, 0.5], "theta": [-0.5, 0.5]},
                                   {"z": [-10.0, None], "vz": [-1.0, 1.0]},
                                   {"x": [None, 1.0], "psi": [-0.1, 0.1]}]))
    pos_weight = st.floats(1e-3, 1e3)
    return MpcConfig(
        N=n, M=draw(st.integers(1, n)),
        output_weights=[draw(pos_weight) for _ in range(4)],
        input_weights=[draw(st.floats(0.0, 100.0)) for _ in range(4)],
        input_rate_weights=[draw(st.floats(1e-3, 100.0)) for _ in range(4)],
        velocity_weights=[draw(st.floats(0.0, 10.0)) for _ in range(3)],
        terminal_cost=draw(st.booleans()), motor_constraints=draw(st.booleans()),
        soft_limits=limits, max_reference_distance=draw(st.sampled_from([0.0, 0.5, 5.0, 1e4])),
        max_iter=draw(st.sampled_from([1, 5, 50, 4000])), fallback_steps=draw(st.integers(0, 8)),
        polishing=draw(st.booleans()),
        # horizontal or yaw limits are per world axis: they need the heading frame off
        yaw_frame_threshold=0.0 if "x" in limits else draw(st.sampled_from([0.0, 0.1, 1.0])))


@share(0.04)
@given(cfg=valid_mpc_configs(), states=st.lists(extreme_states(), min_size=1, max_size=3),
       ref=extreme_references())
def test_any_valid_configuration_with_extreme_states(cfg, states, ref):
    """Including max_iter = 1 (every solve fails: shifted plan, then LQR fallback)."""
    counted("valid_configs")
    model = hover_model(VEHICLE, cfg.Ts, measured=MEASURED)
    ctrl = core_call(MpcController, model, cfg, VEHICLE)
    assume(ctrl is not None)
    for k, x in enumerate(states):
        result = core_call(ctrl.update, k * cfg.Ts, x, ref)
        assert result is not None
        check_command(result.u)


# ---------------------------------------------------------------------------- 4. found cases
# Minimal failing inputs the campaign found (kept as explicit cases so that CI checks them on
# every run, whatever examples hypothesis draws). Each must raise a QuadError (ConfigError),
# not another exception type, and not be accepted.
def _scenario(section: str, value) -> dict:
    mapping = {"name": "found", "duration": 1.0, "controller": {"mpc": {"N": 10, "M": 10}}}
    if "." in section:
        outer, key = section.split(".")
        mapping.setdefault(outer, {})[key] = value
    else:
        mapping[section] = value
    return mapping


FOUND = {
    "mpc state dict": lambda c: c.update(0.0, {"x": 1.0}, None),
    "mpc state empty string": lambda c: c.update(0.0, "", None),
    "mpc state ragged": lambda c: c.update(0.0, [1.0] * 11 + [[1.0]], None),
    "mpc disturbance string": lambda c: c.update(0.0, np.zeros(NX), None, "", "input"),
    "mpc reference samples string": lambda c: c.update(
        0.0, np.zeros(NX), DuckReference("abc", np.zeros((30, 3)), np.zeros((30, 3)),
                                         np.zeros(30))),
    "pipeline measurement dict": lambda c: ControlPipeline(
        VEHICLE, MpcConfig(N=5, M=5), EstimatorConfig()).step(0.0, {"x": 1.0}, None),
    "vehicle omega_max 1e300 (input_bounds overflows)":
        lambda c: VehicleParams(omega_max=1e300).input_bounds(),
    "vehicle km 1e300 (infinite u4 bound)": lambda c: VehicleParams(km=1e300, omega_max=1e5),
    "vehicle mass 1e308 (infinite hover thrust)": lambda c: VehicleParams(mass=1e308),
    # valid-looking integers that freeze a node: building takes minutes and tens of GB (N;
    # measured 0.9 s / 230 MB at N = 3000, linear in N) or OSQP's setup runs for ~20 min
    # (scaling; 1.3 s at 1e5). mpc_node's mpc.* parameters have no range, so `ros2 param set`
    # reaches this.
    "mpc N 10**6": lambda c: MpcConfig(N=10**6, M=1),
    "mpc scaling 10**8": lambda c: MpcConfig(scaling=10**8),
    "scenario controller.mpc true": lambda c: Scenario.from_mapping(
        {"name": "found", "controller": {"mpc": True}}),
    "scenario controller.estimator true": lambda c: Scenario.from_mapping(
        {"name": "found", "controller": {"estimator": True}}),
    "scenario sensor.indices null": lambda c: Scenario.from_mapping(
        _scenario("sensor.indices", None)),
    "scenario sensor.indices [inf]": lambda c: Scenario.from_mapping(
        _scenario("sensor.indices", [math.inf])),
    "scenario sensor.indices ':'": lambda c: Scenario.from_mapping(
        _scenario("sensor.indices", ":")),
    # silently coerced (the project's rule: a clear error, never silent garbage)
    "scenario sensor.indices '012678' (read digit by digit)": lambda c: Scenario.from_mapping(
        _scenario("sensor.indices", "012678")),
    "scenario sensor.indices [0.5, 1, 2, 6, 7, 8] (0.5 truncated to 0)":
        lambda c: Scenario.from_mapping(_scenario("sensor.indices", [0.5, 1, 2, 6, 7, 8])),
    "scenario sensor.noise_std false": lambda c: Scenario.from_mapping(
        _scenario("sensor.noise_std", False)),
    "scenario sensor.noise_std -0.1": lambda c: Scenario.from_mapping(
        _scenario("sensor.noise_std", -0.1)),
    "scenario plant.input_disturbances [0.0]": lambda c: Scenario.from_mapping(
        _scenario("plant.input_disturbances", [0.0])),
    "scenario plant.external [null]": lambda c: Scenario.from_mapping(
        _scenario("plant.external", [None])),
    "scenario trajectory nan": lambda c: Scenario.from_mapping(_scenario("trajectory", math.nan)),
    "scenario trajectory.type []": lambda c: Scenario.from_mapping(
        _scenario("trajectory", {"type": []})),
    "scenario timing.output_dt 5e-324": lambda c: Scenario.from_mapping(
        _scenario("timing.output_dt", 5e-324)),
    "scenario plant.dt_internal 5e-324": lambda c: Scenario.from_mapping(
        _scenario("plant.dt_internal", 5e-324)),
}


@pytest.mark.parametrize("case", sorted(FOUND))
def test_found_cases_raise_only_quad_errors(controller, case):
    controller.reset()
    with pytest.raises(QuadError):
        FOUND[case](controller)


def test_a_refused_huge_measurement_leaves_the_pipeline_unchanged():
    """1.7e308 passes the finiteness check; the estimate it produces overflows in the MPC,
    which raises -- after the estimator already took the measurement. Every later step then
    fails too (the estimate stays ~1e308): one absurd measurement disables the controller."""
    pipeline = ControlPipeline(VEHICLE, MpcConfig(N=10, M=10), EstimatorConfig(), MEASURED)
    pipeline.step(0.0, np.zeros(6), None)
    before = pipeline_state(pipeline)
    with pytest.raises(QuadError):
        pipeline.step(0.02, [0.0, 1.7e308, 0.0, 0.0, 0.0, 0.0], None)
    for a, b in zip(pipeline_state(pipeline), before):
        np.testing.assert_array_equal(a, b)
    check_command(pipeline.step(0.04, np.zeros(6), None).result.u)


@share(0.03)
@given(index=st.integers(0, NX - 1), magnitude=st.floats(1e30, 1e300),
       sign=st.sampled_from([-1.0, 1.0]))
def test_states_beyond_the_solvers_range_are_not_reported_as_solved(controller, index,
                                                                    magnitude, sign):
    """OSQP refuses data beyond 1e30 in ``update`` (it prints "Problem data validation" and
    keeps the previous data); ``solve`` then returns the previous step's solution as
    "solved". Such a state must be refused (QuadError) or handled as a failed solve."""
    counted("beyond_solver_range")
    controller.reset()
    controller.update(0.0, np.zeros(NX), None)
    x = np.zeros(NX)
    x[index] = sign * magnitude
    result = core_call(controller.update, 0.02, x, None)
    if result is not None:
        check_command(result.u)
        assert result.fallback, (f"x[{index}] = {x[index]:g} reported as "
                                 f"{result.solver_status!r} ({result.status.name})")


def test_a_sigint_that_interrupts_a_solve_reaches_python(controller):
    """OSQP replaces the SIGINT handler while it solves: a Ctrl-C then only interrupts the
    solve (status "interrupted", "Solver interrupted" on stdout) and Python's handler never
    runs -- the KeyboardInterrupt of an in-process run is lost, and mpc_node, whose handler
    sets its stop flag, keeps running (test/multiprocess/test_faults.py). A solve that OSQP
    reports as interrupted must hand the signal on to Python."""
    rng = random.Random(2)
    ref = make_trajectory({"type": "circle"})
    received: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    lost = interrupted = 0
    try:
        for _ in range(20):
            timer = threading.Timer(rng.uniform(0.0, 0.004), os.kill,
                                    (os.getpid(), signal.SIGINT))
            controller.reset()
            before = len(received)
            timer.start()
            hit = False
            k, until = 0, time.monotonic() + 0.02
            while time.monotonic() < until:
                x = np.zeros(NX)
                x[0:3] = [math.sin(k), math.cos(k), -1.0 - 0.5 * math.sin(0.3 * k)]
                hit |= controller.update(k * 0.02, x, ref).solver_status == "interrupted"
                k += 1
            timer.join()
            time.sleep(0.001)       # let the handler of a late signal run
            interrupted += hit
            lost += hit and len(received) == before
    finally:
        signal.signal(signal.SIGINT, old)
    assert lost == 0, f"{lost} of {interrupted} SIGINTs that interrupted a solve were lost"


def test_one_noise_std_applies_to_every_measured_index():
    scenario = Scenario.from_mapping(_scenario("sensor.noise_std", 0.1))
    assert scenario.sensor_noise_std == (0.1,) * len(scenario.sensor_indices)
