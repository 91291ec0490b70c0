"""Served node processes (quad_mpc.ros.serve, NodePool): one run after another in the same four
processes gives the bags a fresh set of processes gives, bit for bit, and a bad run does not
take its server down."""

import numpy as np
import pytest

from quad_mpc.analysis import extract
from quad_mpc.bag import BagReader
from quad_mpc.ros import launch
from quad_mpc.ros.process import NodePool
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce

pytestmark = pytest.mark.multiprocess


def _scenario(traj, preset, duration):
    return reproduce.variant(Scenario.load(traj), f"{traj}_{preset}_served", preset, 0.1,
                             duration=duration)


def test_served_runs_equal_fresh_processes_bit_for_bit(tmp_path):
    cases = [_scenario("circle", "fast", 2.0), _scenario("helix", "paper", 5.0),
             _scenario("circle", "fast", 2.0)]
    served = []
    with NodePool(tmp_path / "servers") as pool:
        pids = None
        for i, s in enumerate(cases):
            run = launch.run_ros(s, tmp_path / f"served{i}", timeout=240, pool=pool)
            assert run.ok, run.exit_codes
            now = {name: srv.popen.pid for name, srv in pool.servers.items()}
            assert pids is None or now == pids          # the same four processes throughout
            pids = now
            served.append(extract(run.bag_dir))
            counts = BagReader(run.bag_dir).counts
            assert counts["/quad/measurement"] == s.n_steps
            assert counts["/quad/mpc/status"] == s.n_steps       # nothing lost at the start
            assert counts["/quad/control"] == s.n_steps + 1      # and the final safe command
        assert pool.warm(launch.NODES)
    for i in (0, 1):
        fresh = launch.run_ros(cases[i], tmp_path / f"fresh{i}", timeout=240)
        assert fresh.ok, fresh.exit_codes
        ref = extract(fresh.bag_dir)
        np.testing.assert_array_equal(served[i].states, ref.states)
        np.testing.assert_array_equal(served[i].controls, ref.controls)
    np.testing.assert_array_equal(served[2].states, served[0].states)


def test_a_run_with_bad_parameters_leaves_the_server_serving(tmp_path):
    with NodePool(tmp_path / "servers") as pool:
        bad = pool.run("reference_node", tmp_path / "bad", {"setpoint_rate": -1.0})
        assert bad.wait(120) == 2
        assert "setpoint_rate" in bad.output()[0]
        server = pool.servers["reference_node"]
        assert server.alive() and server.idle
        good = pool.run("reference_node", tmp_path / "good", {"setpoint_rate": 5.0})
        assert pool.servers["reference_node"] is server
        assert good.alive()
        assert good.stop(timeout=30) == 0
        assert "reference revision 0" in good.output()[0]
