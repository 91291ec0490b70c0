"""The start handshake: the four nodes started in any order, with random delays of up to 3 s
between them, always give a clean run: the first measurement is answered (the bag holds every
measurement and a control for each), no lockstep timeout, every node exits cleanly.

All 24 orders take several minutes on this 2-core machine, so a normal run tries 3 of them,
drawn at random (QUAD_MPC_START_SEED fixes the draw; the order and the delays are printed);
QUAD_MPC_START_ORDERS=all tries every one.
"""

from __future__ import annotations

import itertools
import os
import random
import signal
import time

import pytest

from quad_mpc.bag import BagReader

pytestmark = pytest.mark.multiprocess

NODES = ("sim_node", "mpc_node", "reference_node", "recorder_node")
ORDERS = list(itertools.permutations(NODES))
DURATION = 1.0           # [s] of simulated time at the paper's Ts = 0.25 s: 4 steps
STEPS = 4


def _args(name, bag):
    params = ["--params-file", "config/ros/paper.yaml"]
    if name == "sim_node":
        return params + ["-p", f"duration:={DURATION}", "-p", "min_state_subscribers:=1",
                         "-p", "min_measurement_subscribers:=2", "-p", "on_timeout:=stop"]
    if name == "mpc_node":
        return params
    if name == "reference_node":
        return ["-p", "trajectory.type:=circle"]
    return ["-p", f"output_dir:={bag}", "-p", "stop_after_idle:=1.0"]


def fly(order, delays, tmp_path, graph):
    bag = tmp_path / "bag"
    cwd = os.getcwd()
    os.chdir(os.path.join(os.path.dirname(__file__), "..", ".."))   # config/ros/ paths
    procs = {}
    try:
        for name, delay in zip(order, delays):
            time.sleep(delay)
            # no wait for readiness: the point is an arbitrary start order and pace
            procs[name] = graph.start(name, args=["--ros-args", *_args(name, bag)],
                                      ready=False)
        sim_code = procs["sim_node"].wait(120)
        rec_code = procs["recorder_node"].wait(60)
        codes = {"sim_node": sim_code, "recorder_node": rec_code}
        for name in ("mpc_node", "reference_node"):
            codes[name] = procs[name].stop(signal.SIGINT)
        sim_log = "".join(procs["sim_node"].output())
    finally:
        os.chdir(cwd)
    assert codes == dict.fromkeys(codes, 0), (order, delays, codes, sim_log)
    assert "lockstep timeouts: 0" in sim_log, sim_log
    counts = BagReader(bag).counts
    assert counts["/quad/measurement"] == STEPS, (order, counts)
    assert counts["/quad/control"] >= STEPS, (order, counts)     # + the final safe command
    assert counts["/quad/state"] == STEPS * 25 + 1, (order, counts)


def _pick():
    if os.environ.get("QUAD_MPC_START_ORDERS") == "all":
        return ORDERS
    return random.Random(os.environ.get("QUAD_MPC_START_SEED")).sample(ORDERS, 3)


@pytest.mark.parametrize("order", _pick(), ids="-".join)
def test_any_start_order_and_pace_starts_cleanly(order, tmp_path, ros_graph):
    delays = [random.uniform(0.0, 3.0) for _ in order]
    print(f"order {order}, delays {[round(d, 2) for d in delays]}")
    fly(order, delays, tmp_path, ros_graph)

