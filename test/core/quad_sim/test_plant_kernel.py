"""The compiled sub-steps (quad_sim.kernel) give the Python loop's states bit for bit."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from quad_sim.errors import ConfigError, ModelValidityError
from quad_sim.params import VehicleParams
from quad_sim.plant import COMPILE_AFTER, Plant, compiled_kernel

pytestmark = pytest.mark.skipif(compiled_kernel() is None, reason="numba not importable")


def pair(params, **kw):
    """(compiled, Python loop) plants of the same vehicle and disturbances."""
    compiled, python = Plant(params, compiled=True, **kw), Plant(params, compiled=False, **kw)
    compiled.step(np.zeros(12), np.zeros(4), compiled.dt_internal)
    compiled.reset()
    assert compiled.compiled and not python.compiled
    return compiled, python


@pytest.mark.parametrize("lag", [0.0, 0.02], ids=["no lag", "motor lag"])
def test_compiled_substeps_equal_the_python_loop_bit_for_bit(lag):
    rng = np.random.default_rng(11)
    for trial in range(40):
        params = dataclasses.replace(VehicleParams().scaled(mass=rng.uniform(0.8, 1.2)),
                                     motor_time_constant=lag)
        kw = {}
        if trial % 2:
            kw["input_disturbances"] = [{"kind": "constant",
                                         "value": list(rng.uniform(-0.3, 0.3, 4))}]
        if trial % 3:
            kw["external"] = [{"kind": "constant", "force": list(rng.uniform(-1, 1, 3)),
                               "torque": list(rng.uniform(-0.01, 0.01, 3))}]
        a, b = pair(params, **kw)
        x = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-2, 2, 3),
                            rng.uniform(-0.5, 0.5, 2), [rng.uniform(-3.5, 3.5)],
                            rng.uniform(-1, 1, 3)])
        xa = xb = x
        for k in range(25):
            # Saturating commands too (u1 up to twice hover, large torques).
            u = params.hover_thrust * np.array([1.0, 0, 0, 0]) + rng.normal(0, [8, 2, 2, 0.3])
            dt = (0.001, 0.01, 0.25)[k % 3]
            xa, xb = a.step(xa, u, dt), b.step(xb, u, dt)
            assert np.array_equal(xa, xb), (trial, k, xa - xb)
            assert a.t == b.t
            np.testing.assert_array_equal(a.last_rotor_speeds, b.last_rotor_speeds)
            np.testing.assert_array_equal(a.last_applied_input, b.last_applied_input)
            np.testing.assert_array_equal(a.last_disturbed_input, b.last_disturbed_input)


def test_leaving_the_validity_region_raises_the_same_error_and_keeps_the_plant():
    params = VehicleParams()
    a, b = pair(params)
    x = np.zeros(12)
    x[7], x[10] = 1.5, 20.0       # pitching up fast: theta reaches pi/2 within 0.1 s
    errors = []
    for p in (a, b):
        with pytest.raises(ModelValidityError) as info:
            p.step(x, params.hover_thrust * np.array([1.0, 0, 0, 0]), 0.1)
        errors.append(str(info.value))
        assert p.t == 0.0 and not p._stepped
    assert errors[0] == errors[1]
    assert "left the model's validity region" in errors[0]


def test_policy_switches_after_the_python_loop_paid_for_it():
    from quad_sim import plant as plant_module

    saved = dict(plant_module._KERNEL)
    try:
        plant_module._KERNEL.update(module=None, python_substeps=0)
        auto, never = Plant(compiled=None), Plant(compiled=False)
        x, u = np.zeros(12), np.array([VehicleParams().hover_thrust, 0.0, 0.0, 0.0])
        auto.step(x, u, 0.1)
        assert not auto.compiled                     # 100 sub-steps: far from paying
        plant_module._KERNEL["python_substeps"] = COMPILE_AFTER
        xa, xn = auto.step(x, u, 0.1), never.step(x, u, 0.1)
        assert auto.compiled and not never.compiled
        np.testing.assert_array_equal(xa, xn)
        assert Plant().step(x, u, 0.01) is not None and plant_module._KERNEL["module"]
    finally:
        plant_module._KERNEL.update(saved)
    with pytest.raises(ConfigError, match="compiled"):
        Plant(compiled="yes")


def test_disabled_by_environment_variable():
    code = ("import numpy as np; from quad_sim.plant import Plant; p = Plant(compiled=True); "
            "p.step(np.zeros(12), np.zeros(4), 0.01); print(p.compiled)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"QUAD_SIM_NUMBA": "0", "PATH": ""}, check=True,
                         cwd=str(__import__("pathlib").Path(__file__).resolve().parents[3]))
    assert out.stdout.strip() == "False"
