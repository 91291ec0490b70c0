"""Plant API: determinism, chunking independence, disturbances, sensor, errors, batch mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_sim import dynamics
from quad_sim.batch import BatchPlant, wrap_angles
from quad_sim.disturbances import (ConstantWrench, GaussianStream, GustWrench, RandomGusts,
                                   SineInput, StepInput, WhiteInput, make_external,
                                   make_input_disturbance, parse_external,
                                   parse_input_disturbances)
from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import VehicleParams
from quad_sim.plant import Plant, wrap_angle
from quad_sim.sensor import Sensor, SensorConfig
from quad_sim.state import PHI, PSI, THETA, VX

PARAMS = VehicleParams()
HOVER = dynamics.hover_input(PARAMS)

INPUTS = [
    {"kind": "constant", "value": [0.1, 0.1, 0.1, 0.1]},
    {"kind": "step", "value": [0.5, 0.0, 0.01, 0.0], "t_start": 0.105},
    {"kind": "white", "std": [0.3, 0.02, 0.02, 0.002], "period": 0.01, "seed": 3},
    {"kind": "sine", "amplitude": [0.2, 0.0, 0.0, 0.001], "frequency": 0.5, "phase": 0.3},
]
EXTERNAL = [
    {"kind": "constant_force", "force": [0.2, 0.0, 0.0]},
    {"kind": "gust", "force": [0.0, 0.5, 0.0], "torque": [0.0, 0.0, 0.001], "t_start": 0.2,
     "duration": 0.4},
    {"kind": "random_gusts", "max_force": [1.0, 1.0, 0.2], "interval": 0.15, "duration": 0.1,
     "seed": 1},
    {"kind": "white", "force_std": [0.1, 0.1, 0.1], "period": 0.02},
]


def _plant(seed=0, lag=0.0, inputs=INPUTS, external=EXTERNAL):
    return Plant(PARAMS.replace(motor_time_constant=lag), 1e-3, inputs, external, seed=seed)


def _x0():
    x = np.zeros(12)
    x[[2, PHI, THETA, PSI]] = [-4.0, 0.05, -0.03, 3.1]
    return x


def _simulate(plant, chunk, total=0.75, sensor=None):
    """Run with a fixed command schedule (changes every 0.25 s); returns states (and y)."""
    x, out, ys = _x0(), [], []
    for block in range(round(total / 0.25)):
        u = HOVER + [0.01 * block, 0.001, -0.001, 0.0002 * block]
        for _ in range(round(0.25 / chunk)):
            x = plant.step(x, u, chunk)
        out.append(x)
        if sensor is not None:
            ys.append(sensor.measure(x, plant.t))
    return np.array(out), np.array(ys)


# ------------------------------------------------------------------ determinism
@pytest.mark.parametrize("lag, inputs, external", [
    (0.0, INPUTS, EXTERNAL), (0.03, INPUTS, EXTERNAL), (0.0, (), ()), (0.03, (), ()),
    (0.0, INPUTS, ()), (0.0, (), EXTERNAL)])
def test_chunking_does_not_change_the_result(lag, inputs, external):
    reference, _ = _simulate(_plant(lag=lag, inputs=inputs, external=external), 0.25)
    for chunk in (0.01, 0.05, 0.001):
        states, _ = _simulate(_plant(lag=lag, inputs=inputs, external=external), chunk)
        assert np.array_equal(states, reference), chunk


def test_same_seed_is_bit_identical_and_other_seeds_differ():
    def run(plant_seed, sensor_seed):
        sensor = Sensor(noise_std=[0.01, 0.01, 0.01, 0.001, 0.001, 0.001], seed=sensor_seed)
        return _simulate(_plant(seed=plant_seed), 0.25, sensor=sensor)

    (xa, ya), (xb, yb) = run(7, 2), run(7, 2)
    assert np.array_equal(xa, xb) and np.array_equal(ya, yb)
    xc, yc = run(8, 3)
    assert not np.array_equal(xa, xc) and not np.array_equal(ya, yc)
    # The spec's own seed matters too.
    inputs = [dict(INPUTS[2], seed=4)]
    xd, _ = _simulate(_plant(seed=7, inputs=inputs, external=()), 0.25)
    xe, _ = _simulate(_plant(seed=7, inputs=INPUTS[2:3], external=()), 0.25)
    assert not np.array_equal(xd, xe)


def test_reset_reproduces_the_run():
    plant = _plant(lag=0.02)
    first, _ = _simulate(plant, 0.05)
    assert plant.t == pytest.approx(0.75)
    plant.reset()
    assert plant.t == 0.0 and plant.motor_state is None
    again, _ = _simulate(plant, 0.05)
    assert np.array_equal(first, again)


def test_time_offset_shifts_time_dependent_disturbances():
    step = [{"kind": "step", "value": [0.0, 0.05, 0.0, 0.0], "t_start": 10.1}]
    plant = Plant(input_disturbances=step, t0=10.0)
    x = plant.step(np.zeros(12), HOVER, 0.1)
    assert np.all(x == 0.0) and plant.t == pytest.approx(10.1)
    x = plant.step(x, HOVER, 0.1)
    assert x[PHI] > 0.0
    np.testing.assert_allclose(plant.last_disturbed_input, HOVER + [0, 0.05, 0, 0])


# ------------------------------------------------------------------ disturbance specs
def test_input_disturbance_values():
    step = make_input_disturbance({"kind": "step", "value": 2.0, "t_start": 1.0, "t_end": 2.0})
    assert isinstance(step, StepInput)
    assert step.at(0.999).tolist() == [0.0] * 4
    assert step.at(1.0).tolist() == [2.0] * 4 and step.at(1.5).tolist() == [2.0] * 4
    assert step.at(2.0).tolist() == [0.0] * 4
    sine = make_input_disturbance({"kind": "sine", "amplitude": [1, 2, 3, 4], "frequency": 2})
    assert isinstance(sine, SineInput)
    np.testing.assert_allclose(sine.at(0.125), [1, 2, 3, 4], atol=1e-15)


def test_white_input_is_held_per_period_and_has_the_right_std():
    white = WhiteInput(std=(1.0, 2.0, 0.0, 0.5), period=0.01, seed=5)
    d = white.evaluator(seed=0)
    assert d(0.0) == d(0.0099) and d(0.0) != d(0.01)
    assert d(0.02) == white.evaluator(seed=0)(0.02)          # pure function of t
    samples = np.array([d(0.01 * j) for j in range(20000)])
    np.testing.assert_allclose(samples.std(axis=0), [1.0, 2.0, 0.0, 0.5], rtol=0.03)
    np.testing.assert_allclose(samples.mean(axis=0), 0.0, atol=0.05)
    other = np.array([white.evaluator(seed=1)(0.01 * j) for j in range(100)])
    assert not np.array_equal(other, samples[:100])


def test_gaussian_stream_is_keyed_on_the_index():
    a, b = GaussianStream((1, 2), 3, block=16), GaussianStream((1, 2), 3, block=16)
    forward = [a.sample(j) for j in range(-40, 40)]
    backward = [b.sample(j) for j in reversed(range(-40, 40))][::-1]
    assert forward == backward
    assert len(set(forward)) == 80


def test_external_wrench_values():
    gust = make_external({"kind": "gust", "force": [2, 0, 0], "t_start": 1, "duration": 2})
    assert isinstance(gust, GustWrench)
    assert gust.at(0.5).tolist() == [0.0] * 6
    np.testing.assert_allclose(gust.at(2.0), [2, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(gust.at(1.5), [1, 0, 0, 0, 0, 0])
    assert gust.at(3.5).tolist() == [0.0] * 6
    const = make_external({"kind": "constant_torque", "torque": [0, 0, 0.1]})
    assert const == ConstantWrench(torque=(0, 0, 0.1))
    rg = RandomGusts(interval=1.0, duration=0.5, max_force=(1, 2, 3), probability=0.5, seed=9)
    w = rg.evaluator(seed=2)
    values = np.array([w(0.01 * j) for j in range(5000)])
    assert np.all(np.abs(values[:, :3]) <= [1, 2, 3]) and np.all(values[:, 3:] == 0.0)
    assert 0 < np.count_nonzero(np.abs(values).sum(axis=1)) < 5000 * 0.5
    assert np.array_equal(values, [rg.evaluator(seed=2)(0.01 * j) for j in range(5000)])


def test_disturbances_move_the_vehicle_as_expected():
    wind = [{"kind": "constant_force", "force": [0.5, 0.0, 0.0]}]
    x = Plant(external=wind).step(np.zeros(12), HOVER, 1.0)
    m, kt = PARAMS.mass, PARAMS.kt[0]
    assert x[VX] == pytest.approx(0.5 / kt * (1 - math.exp(-kt / m)), rel=1e-9)
    torque = [{"kind": "constant", "torque": [0.001, 0.0, 0.0]}]
    x = Plant(external=torque).step(np.zeros(12), HOVER, 0.5)
    assert x[PHI] > 0.0


@pytest.mark.parametrize("spec", [
    {"kind": "nope", "value": 1},
    {"kind": "constant", "value": [1, 2, 3]},
    {"kind": "constant", "valeu": [1, 2, 3, 4]},
    {"kind": "step", "value": 1.0},
    {"kind": "step", "value": 1.0, "t_start": 2.0, "t_end": 1.0},
    {"kind": "white", "std": -1.0, "period": 0.01},
    {"kind": "white", "std": 1.0, "period": 0.0},
    {"kind": "white", "std": 1.0, "period": 0.01, "seed": -1},
    {"kind": "sine", "amplitude": [float("nan")] * 4, "frequency": 1.0},
    "constant",
])
def test_bad_input_disturbance_specs(spec):
    with pytest.raises(ConfigError):
        make_input_disturbance(spec)


@pytest.mark.parametrize("spec", [
    {"kind": "wind"},
    {"kind": "constant_force", "torque": [0, 0, 0]},
    {"kind": "constant_force"},
    {"kind": "gust", "force": [1, 0, 0], "t_start": 0, "duration": -1},
    {"kind": "random_gusts", "interval": 1.0, "duration": 2.0},
    {"kind": "random_gusts", "interval": 1.0, "duration": 0.5, "probability": 1.5},
    {"kind": "white", "force_std": [1, 1], "period": 0.1},
])
def test_bad_external_specs(spec):
    with pytest.raises(ConfigError):
        make_external(spec)


def test_parse_lists():
    assert len(parse_input_disturbances(INPUTS)) == 4
    assert len(parse_external(EXTERNAL)) == 4
    assert parse_external(None) == ()
    with pytest.raises(ConfigError):
        parse_input_disturbances({"kind": "constant", "value": 0.1})
    with pytest.raises(ConfigError):
        Plant(input_disturbances={"kind": "constant", "value": 0.1})


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("x, u, dt, error", [
    (np.full(12, np.nan), HOVER, 0.01, ModelValidityError),
    (np.r_[np.zeros(11), np.inf], HOVER, 0.01, ModelValidityError),
    (np.zeros(11), HOVER, 0.01, ConfigError),
    (np.zeros((12, 1)), HOVER, 0.01, ConfigError),
    ("state", HOVER, 0.01, ConfigError),
    (np.zeros(12), np.r_[HOVER[:3], np.nan], 0.01, ConfigError),
    (np.zeros(12), HOVER[:3], 0.01, ConfigError),
    (np.zeros(12), HOVER, 0.0015, ConfigError),
    (np.zeros(12), HOVER, 0.0, ConfigError),
    (np.zeros(12), HOVER, -0.01, ConfigError),
    (np.zeros(12), HOVER, float("nan"), ConfigError),
    (np.r_[np.zeros(7), math.pi / 2, np.zeros(4)], HOVER, 0.01, ModelValidityError),
    (np.r_[np.zeros(7), -math.pi / 2 + 1e-7, np.zeros(4)], HOVER, 0.01, ModelValidityError),
])
def test_bad_arguments_raise(x, u, dt, error):
    plant = Plant()
    with pytest.raises(error):
        plant.step(x, u, dt)
    assert plant.t == 0.0


def test_pitch_singularity_during_a_step_raises_and_changes_nothing():
    # Without gyroscopics a pure pitch moment keeps phi = psi = 0, so theta runs into pi/2
    # (with them the roll coupling makes the Euler angles pass beside the singularity).
    plant = Plant(PARAMS.replace(rotor_inertia=0.0))
    x = plant.step(np.zeros(12), HOVER, 0.01)
    with pytest.raises(ModelValidityError, match="theta"):
        plant.step(x, HOVER + [0.0, 0.0, 2.0, 0.0], 2.0)   # strong nose-up moment
    assert plant.t == pytest.approx(0.01)
    # Still usable afterwards.
    assert np.isfinite(plant.step(x, HOVER, 0.01)).all()


def test_dt_multiple_tolerance_and_bad_constructor_arguments():
    plant = Plant(dt_internal=0.002)
    plant.step(np.zeros(12), HOVER, 0.01 * (1 + 1e-12))
    assert plant.t == pytest.approx(0.01, abs=1e-15)
    for kwargs in ({"dt_internal": 0.0}, {"dt_internal": "a"}, {"seed": -1}, {"seed": 1.5},
                   {"params": {"mass": 1.0}}, {"t0": float("inf")}):
        with pytest.raises(ConfigError):
            Plant(**kwargs)
    with pytest.raises(ConfigError):
        Plant().reset(0.0, rotor_speeds=[1, 2, 3, 4])     # no motor lag configured


def test_angles_are_wrapped():
    plant = Plant()
    x0 = np.zeros(12)
    x0[[PHI, PSI, 11]] = [7.0, -4.0, 0.0]
    x = plant.step(x0, HOVER, 0.01)
    assert x[PHI] == pytest.approx(7.0 - 2 * math.pi) and x[PSI] == pytest.approx(
        -4.0 + 2 * math.pi)
    x0 = np.zeros(12)
    x0[[PSI, 11]] = [math.pi - 1e-3, 1.0]     # yawing through +pi
    x = plant.step(x0, HOVER, 0.01)
    assert -math.pi < x[PSI] < -math.pi + 0.01
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    np.testing.assert_allclose(wrap_angles(np.array([7.0, -4.0, 0.5, -math.pi])),
                               [wrap_angle(a) for a in (7.0, -4.0, 0.5, -math.pi)], rtol=0)


# ------------------------------------------------------------------ sensor
def test_sensor_defaults_and_noise():
    x = np.arange(12) * 0.1
    clean = Sensor()
    assert clean.indices == (0, 1, 2, 6, 7, 8)
    np.testing.assert_array_equal(clean.measure(x, 0.0), x[[0, 1, 2, 6, 7, 8]])
    std = [0.1, 0.2, 0.3, 0.01, 0.02, 0.03]
    noisy = Sensor(noise_std=std, seed=4)
    ys = np.array([noisy.measure(x, 0.0) for _ in range(20000)])
    np.testing.assert_allclose(ys.std(axis=0), std, rtol=0.03)
    np.testing.assert_allclose(ys.mean(axis=0), x[[0, 1, 2, 6, 7, 8]], atol=0.01)
    noisy.reset()
    assert np.array_equal(noisy.measure(x, 0.0), ys[0])
    assert not np.array_equal(Sensor(noise_std=std, seed=5).measure(x, 0.0), ys[0])


def test_sensor_period_keys_noise_on_time_and_wraps_yaw():
    sensor = Sensor(indices=(8, 3), noise_std=0.1, seed=1, period=0.25)
    x = np.zeros(12)
    x[PSI] = math.pi - 1e-9
    a, b, c = sensor.measure(x, 0.5), sensor.measure(x, 0.5), sensor.measure(x, 0.75)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.shape == (2,) and all(-math.pi < y <= math.pi for y in (a[0], c[0]))


def test_sensor_config_from_mapping_and_errors():
    sensor = Sensor.from_mapping({"indices": [0, 1, 2], "noise_std": [0.1, 0.1, 0.1],
                                  "seed": 2})
    assert sensor.indices == (0, 1, 2) and sensor.size == 3
    assert SensorConfig.from_mapping(None) == SensorConfig()
    for bad in ({"indices": [0, 12]}, {"indices": [0, 0]}, {"indices": []},
                {"noise_std": [0.1, 0.1]}, {"noise_std": -1.0}, {"seed": -2},
                {"period": 0.0}, {"rate": 10}):
        with pytest.raises(ConfigError):
            SensorConfig.from_mapping(bad)
    with pytest.raises(ConfigError):
        sensor.measure(np.zeros(11), 0.0)
    with pytest.raises(ModelValidityError):
        sensor.measure(np.full(12, np.nan), 0.0)


# ------------------------------------------------------------------ batch
def _batch_case(n=4, seed=0):
    rng = np.random.default_rng(seed)
    params = [PARAMS.scaled(*rng.uniform(0.8, 1.2, 5)) for _ in range(n)]
    params[1] = params[1].replace(motor_time_constant=0.03)
    X = np.zeros((n, 12))
    X[:, 2] = -4.0
    X[:, 3:6] = rng.uniform(-1, 1, (n, 3))
    X[:, 6:9] = rng.uniform(-0.4, 0.4, (n, 3))
    X[:, 9:] = rng.uniform(-0.5, 0.5, (n, 3))
    U = HOVER + rng.uniform(-0.2, 0.2, (n, 4)) * [10, 0.2, 0.2, 0.05]
    U[2] = [85.0, 3.0, 0.0, 0.3]       # a saturated vehicle
    return params, X, U, rng


def test_batch_equals_single_plants():
    params, X, U, rng = _batch_case()
    force, torque = rng.uniform(-0.3, 0.3, (4, 3)), rng.uniform(-0.003, 0.003, (4, 3))
    batch = BatchPlant(params, 1e-3, 4)
    singles = [Plant(p, external=[{"kind": "constant", "force": f.tolist(),
                                   "torque": t.tolist()}])
               for p, f, t in zip(params, force, torque)]
    xb, xs = X.copy(), [x.copy() for x in X]
    for k in range(6):
        u = U + 0.01 * k
        xb = batch.step(xb, u, 0.05, force, torque)
        xs = [p.step(x, ui, 0.05) for p, x, ui in zip(singles, xs, u)]
        np.testing.assert_allclose(xb, np.array(xs), rtol=1e-12, atol=1e-12)
    assert batch.t == pytest.approx(singles[0].t)
    np.testing.assert_allclose(batch.last_applied_input,
                               [p.last_applied_input for p in singles], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(batch.last_rotor_speeds,
                               [p.last_rotor_speeds for p in singles], rtol=1e-12)


def test_batch_one_params_and_broadcast_input():
    batch = BatchPlant(PARAMS, 1e-3, 3)
    X = np.zeros((3, 12))
    out = batch.step(X, HOVER, 0.1)
    assert out.shape == (3, 12)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)


def test_batch_invalid_vehicles():
    X = np.zeros((3, 12))
    X[1, THETA] = 1.4
    U = np.tile(HOVER, (3, 1))
    U[1, 2] += 3.0                                   # drives vehicle 1 into the singularity
    raising = BatchPlant(PARAMS, 1e-3, 3)
    with pytest.raises(ModelValidityError, match=r"\[1\]"):
        raising.step(X, U, 1.0)
    assert raising.t == 0.0
    flagging = BatchPlant(PARAMS, 1e-3, 3, on_invalid="flag")
    out = flagging.step(X, U, 1.0)
    assert flagging.valid.tolist() == [True, False, True]
    assert abs(out[1, THETA]) < math.pi / 2 and np.isfinite(out).all()
    np.testing.assert_allclose(out[[0, 2]], 0.0, atol=1e-12)
    X[0, 0] = np.nan
    out = flagging.step(X, U, 0.01)
    assert flagging.valid.tolist() == [False, False, True]
    with pytest.raises(ConfigError):
        flagging.step(np.zeros((2, 12)), U, 0.01)
    with pytest.raises(ConfigError):
        flagging.step(np.zeros((3, 12)), np.full(4, np.nan), 0.01)
    with pytest.raises(ConfigError):
        BatchPlant([PARAMS, PARAMS], 1e-3, 3)
    with pytest.raises(ConfigError):
        BatchPlant(PARAMS, 1e-3, 3, on_invalid="ignore")


def test_batch_matches_single_with_motor_lag_over_many_calls():
    params = PARAMS.replace(motor_time_constant=0.02)
    batch, single = BatchPlant(params, 1e-3, 2), Plant(params)
    X = np.zeros((2, 12))
    xs = np.zeros(12)
    for k in range(10):
        u = HOVER + [0.5 * (-1) ** k, 0.01, 0.0, 0.0]
        X = batch.step(X, u, 0.02)
        xs = single.step(xs, u, 0.02)
    np.testing.assert_allclose(X[0], xs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(batch.motor_state[0], single.motor_state, rtol=1e-12)
    assert X[0, VX] == X[1, VX]
