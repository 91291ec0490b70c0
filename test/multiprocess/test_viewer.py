"""viewer_node as a process: it listens on 127.0.0.1 only, a Foxglove WebSocket client receives
the vehicle's poses during a live lockstep run, and they are the states the run flew; clients
that send garbage and drop their connections leave the run exactly as it is without a viewer."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import numpy as np
import pytest

import foxglove_ws as ws
from quad_mpc import closed_loop, frames
from quad_mpc.analysis import compute, evaluate
from quad_mpc.analysis.extract import extract
from quad_mpc.ros import launch
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce
from quad_mpc.viewer.scene import CHANNELS
from quad_mpc.ros.process import NodeProcess

pytestmark = pytest.mark.multiprocess


def _listening(proc: NodeProcess, timeout: float = 30.0) -> list[tuple[str, int]]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.alive(), proc.output()[1]
        found = ws.listening_sockets(proc.pid)
        if found:
            return found
        time.sleep(0.1)
    raise AssertionError(f"viewer_node did not listen within {timeout} s: {proc.output()}")


def test_listens_on_loopback_only_and_stops_cleanly(ros_graph):
    proc = ros_graph.start("viewer_node", args=["--ros-args", "-p", "port:=0"])
    sockets = _listening(proc)
    code = proc.stop()
    out, err = proc.output()
    assert {addr for addr, _ in sockets} == {"127.0.0.1"}, sockets
    (port,) = {p for _, p in sockets}
    assert f"ws://127.0.0.1:{port}" in out + err
    assert code == 0 and "Traceback" not in out + err


def test_a_bad_port_is_one_clear_error(ros_graph):
    first = ros_graph.start("viewer_node", args=["--ros-args", "-p", "port:=0"])
    (_, port), = _listening(first)
    second = ros_graph.start("viewer_node", args=["--ros-args", "-p", f"port:={port}"],
                             ready=False)      # it exits at once
    code = ros_graph.wait_for_exit(second, 60)
    out, err = second.output()
    assert code == 2   # a port that cannot be served is a bad parameter value
    assert f"cannot serve the live view on 127.0.0.1:{port}" in err
    assert "Traceback" not in out + err


class _Clients:
    """In one asyncio thread: a client that records /tf, and clients that misbehave."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.poses: list[tuple[int, dict]] = []
        self.subscribed = threading.Event()
        self.stop = threading.Event()
        self.garbage_sent = 0
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:   # reported by the test, not lost in the thread
            self.error = exc

    async def _main(self) -> None:
        conn = await ws.connect(self.port)
        subs = await ws.subscribe(conn, [CHANNELS["tf"]])
        self.subscribed.set()
        bad = asyncio.create_task(self._misbehave())
        while not self.stop.is_set():
            try:
                msg = await asyncio.wait_for(conn.read_message(), 0.2)
            except asyncio.TimeoutError:
                continue
            if msg is None:
                raise ConnectionError("the viewer closed the good client's connection")
            data = ws.parse_data(msg)
            if data is not None and subs.get(data[0]) == CHANNELS["tf"]:
                for tf in ws.frame_transforms(data[2]):
                    self.poses.append((data[1], tf))
        await bad
        conn.close()

    async def _misbehave(self) -> None:
        rng = np.random.default_rng(7)
        garbage = [rng.bytes(64), b"\x01" * 3, "not json {", json.dumps({"op": "subscribe"}),
                   json.dumps({"op": "subscribe", "subscriptions": [{"id": "x"}]}),
                   json.dumps({"op": "unsubscribe", "subscriptionIds": [99]}), "\u00ff" * 1000]
        while not self.stop.is_set():
            conn = await ws.connect(self.port)
            for g in garbage:
                await conn.write_message(g, binary=isinstance(g, bytes))
                self.garbage_sent += 1
            if self.garbage_sent % 2:
                conn.close()                      # a polite close
            else:
                conn.stream.close()               # the TCP connection just drops
            await asyncio.sleep(0.1)


def test_live_poses_match_the_state_and_bad_clients_change_nothing(tmp_path, ros_graph):
    # The paper's Ts = 0.25 s leaves room for a solver time limit that a loaded machine does not
    # reach: a solve cut short by the wall clock would differ from the in-process run for
    # reasons that have nothing to do with the viewer.
    scenario = reproduce._variant(Scenario.load("circle"), "circle_viewer", "paper", 0.1,
                                  duration=4.0).with_mpc(time_limit=0.2)
    viewer = ros_graph.start("viewer_node", args=["--ros-args", "-p", "port:=0"])
    (_, port), = _listening(viewer)
    clients = _Clients(port)
    assert clients.subscribed.wait(60), clients.error
    try:
        run = launch.run_ros(scenario, tmp_path / "bag", timeout=240)
    finally:
        clients.stop.set()
        clients.thread.join(30)
    assert viewer.alive(), viewer.output()
    code = viewer.stop()
    out, err = viewer.output()
    assert clients.error is None, repr(clients.error)
    assert clients.garbage_sent > 0
    assert code == 0 and "Traceback" not in out + err, err
    assert run.ok, run.exit_codes

    # The run is the run without a viewer (the in-process run equals the ROS one: e2e tests).
    ros = compute(run.bag_dir).to_json()["tracking"]
    local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
    for ax in "xyz":
        assert abs(ros[ax]["rmse"] - local[ax]["rmse"]) <= 1e-9, (ax, ros[ax], local[ax])

    # Every pose received is the recorded state at its stamp, in ENU.
    data = extract(run.bag_dir)
    states = dict(zip(data.t_ns.tolist(), data.states))
    assert len(clients.poses) >= 20, f"only {len(clients.poses)} poses received"
    stamps = [tf["t_ns"] for _, tf in clients.poses]
    assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
    for log_ns, tf in clients.poses:
        assert log_ns == tf["t_ns"]                 # logged at simulated time
        assert (tf["parent"], tf["child"]) == (frames.WORLD_ENU, frames.BODY_FLU)
        enu = frames.state_to_enu(states[tf["t_ns"]])
        np.testing.assert_allclose(tf["translation"], enu["position"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(tf["rotation"], enu["orientation"], rtol=0, atol=1e-12)


def test_only_the_sdk_subprotocol_is_answered(ros_graph):
    """foxglove-sdk 0.30 speaks foxglove.sdk.v1; a client asking only for the older
    foxglove.websocket.v1 gets HTTP 400 (what the tests' client must ask for)."""
    from tornado.httpclient import HTTPClientError
    from tornado.websocket import websocket_connect

    async def attempt(protocol):
        conn = await websocket_connect(f"ws://127.0.0.1:{port}", subprotocols=[protocol])
        chosen = conn.selected_subprotocol
        conn.close()
        return chosen

    proc = ros_graph.start("viewer_node", args=["--ros-args", "-p", "port:=0"])
    (_, port), = _listening(proc)
    assert asyncio.run(attempt(ws.SUBPROTOCOL)) == ws.SUBPROTOCOL
    with pytest.raises(HTTPClientError, match="400"):
        asyncio.run(attempt("foxglove.websocket.v1"))
    proc.stop()


def test_a_fleet_is_shown_vehicle_by_vehicle_and_bad_clients_change_nothing(tmp_path,
                                                                             ros_graph):
    """Two vehicles of a fleet: every received pose is its own vehicle's recorded state, in its
    own body frame, and each vehicle flies its solo run."""
    from quad_mpc.fleet import Fleet

    fleet = Fleet.from_mapping({
        "name": "viewer_fleet", "duration": 1.5, "controller": {"preset": "paper"},
        "trajectory": {"type": "circle"},
        "fleet": {"uav1": {"plant": {"initial_state": [0, 1, -4] + [0] * 9}},
                  "uav2": {"trajectory": {"type": "setpoint", "position": [3, 2, -5]},
                           "plant": {"initial_state": [2, 2, -4] + [0] * 9}}}})
    viewer = ros_graph.start("viewer_node", args=["--ros-args", "-p", "port:=0", "-p",
                                                  "vehicles:=[uav1, uav2]"])
    (_, port), = _listening(viewer)
    clients = _Clients(port)
    assert clients.subscribed.wait(60), clients.error
    try:
        run = launch.run_ros(fleet, tmp_path / "bag", timeout=240)
    finally:
        clients.stop.set()
        clients.thread.join(30)
    assert viewer.alive(), viewer.output()
    code = viewer.stop()
    out, err = viewer.output()
    assert clients.error is None, repr(clients.error)
    assert clients.garbage_sent > 0
    assert code == 0 and "Traceback" not in out + err, err
    assert run.ok, run.exit_codes

    by_frame: dict[str, list] = {}
    for _, tf in clients.poses:
        by_frame.setdefault(tf["child"], []).append(tf)
    assert set(by_frame) == {"uav1/base_link", "uav2/base_link"}, set(by_frame)
    for ns, scenario in fleet:
        ros = evaluate(extract(run.bag_dir, ns)).to_json()["tracking"]
        local = evaluate(closed_loop.run(scenario)).to_json()["tracking"]
        assert all(abs(ros[a]["rmse"] - local[a]["rmse"]) <= 1e-9 for a in "xyz"), ns
        data = extract(run.bag_dir, ns)
        states = dict(zip(data.t_ns.tolist(), data.states))
        received = by_frame[f"{ns[1:]}/base_link"]
        assert len(received) >= 10
        for tf in received:
            assert tf["parent"] == frames.WORLD_ENU
            enu = frames.state_to_enu(states[tf["t_ns"]])
            np.testing.assert_allclose(tf["translation"], enu["position"], rtol=0, atol=1e-12)


def test_the_readme_live_view_block_shows_the_run_to_a_client(tmp_path):
    """The README's live-view block as written (on a free port instead of 8765, which another
    session on the machine may hold): a WebSocket client receives the reproduce run's poses."""
    import os
    import signal
    import socket
    import subprocess

    from doc_blocks import doc_block, runnable

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    script = runnable(doc_block("live-view"), tmp_path).replace(
        "viewer_node &", f"viewer_node --ros-args -p port:={port} &")
    assert f"port:={port}" in script
    proc = subprocess.Popen(["bash", "-c", "set -e\n" + script], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    poses: list[int] = []
    error: list[BaseException] = []
    done = threading.Event()

    async def client() -> None:
        conn = await ws.connect(port, timeout=120)
        subs = await ws.subscribe(conn, [CHANNELS["tf"]], timeout=120)
        while not done.is_set():
            try:
                msg = await asyncio.wait_for(conn.read_message(), 0.2)
            except asyncio.TimeoutError:
                continue
            if msg is None:
                return
            data = ws.parse_data(msg)
            if data is not None and subs.get(data[0]) == CHANNELS["tf"]:
                poses.append(data[1])

    def run() -> None:
        try:
            asyncio.run(client())
        except BaseException as exc:   # reported by the test
            error.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        log = proc.communicate(timeout=400)[0]
    finally:
        done.set()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        thread.join(30)
    assert proc.returncode == 0, log[-3000:]
    assert "--ros-domain caller" in log and "Traceback" not in log, log[-3000:]
    assert not error or isinstance(error[0], ConnectionError), repr(error)
    assert len(poses) >= 20, (len(poses), log[-2000:])
    assert poses == sorted(poses) and poses[-1] > poses[0]
