"""Project executables as separate processes: resolution like `ros2 run`, clean start/stop,
cross-process pub/sub, and DDS sockets confined to loopback."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

from quad_mpc.ros import conversions as cv
from quad_msgs.msg import QuadState
from quad_mpc.ros.process import executable

pytestmark = pytest.mark.multiprocess

NODES = ["sim_node", "mpc_node", "reference_node", "recorder_node"]
TOOLS = ["replay", "analyze", "reproduce"]


@pytest.mark.parametrize("name", NODES + TOOLS)
def test_executable_resolves_like_ros2_run(name):
    path = str(executable(name))
    assert path.endswith(f"lib/quad_mpc/{name}")


@pytest.mark.parametrize("name", TOOLS)
def test_tools_answer_help(name):
    out = subprocess.run([executable(name), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "usage" in out.stdout.lower()
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("name,sig", [(n, signal.SIGINT) for n in NODES]
                         + [("mpc_node", signal.SIGTERM), ("recorder_node", signal.SIGTERM)])
def test_node_starts_with_ros_args_and_stops_cleanly(name, sig, tmp_path, ros_graph):
    renamed = f"t_{name}_{os.getpid()}"
    args = ["--ros-args", "-r", f"__node:={renamed}", "--log-level", "info"]
    if name == "recorder_node":
        args += ["-p", f"output_dir:={tmp_path / 'bag'}"]
    proc = ros_graph.start(name, args=args, node=renamed)     # on the graph under that name
    t0 = time.monotonic()
    code = proc.stop(sig, timeout=10)
    elapsed = time.monotonic() - t0
    out, err = proc.output()
    assert code == 0, err
    assert elapsed < 2.5, f"{name} took {elapsed:.2f} s to stop"
    assert "Traceback" not in err + out


def test_state_across_processes(ros_graph):
    script = Path(__file__).with_name("pub_state.py")
    states = ros_graph.probe("/quad/state", QuadState,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    child = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, start_new_session=True)
    try:
        (first,) = states.wait(1, timeout=20.0)        # the child is on the test's domain
    finally:
        child.send_signal(signal.SIGINT)
        child.wait(10)
    np.testing.assert_array_equal(cv.msg_to_state(first), np.arange(12) / 10)


# ------------------------------------------------------------------------ network confinement
def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _proc_net(kind: str) -> dict[int, str]:
    """inode -> local address for /proc/net/<kind> (udp, udp6, tcp, tcp6)."""
    table = {}
    for line in Path(f"/proc/net/{kind}").read_text().splitlines()[1:]:
        cols = line.split()
        local, inode = cols[1], int(cols[9])
        addr_hex = local.split(":")[0]
        if len(addr_hex) == 8:   # IPv4, little-endian hex
            addr = ".".join(str(int(addr_hex[i:i + 2], 16)) for i in (6, 4, 2, 0))
        else:
            addr = "ipv6:" + addr_hex
        table[inode] = addr
    return table


def _allowed(addr: str) -> bool:
    if addr.startswith("ipv6:"):
        return addr == "ipv6:" + "0" * 24 + "01000000"   # ::1
    first = int(addr.split(".")[0])
    return addr.startswith("127.") or 224 <= first <= 239   # loopback or a multicast group


def test_dds_sockets_stay_on_loopback(ros_graph):
    names = [f"t_sock_sim_{os.getpid()}", f"t_sock_mpc_{os.getpid()}"]
    sim = ros_graph.start("sim_node", args=["--ros-args", "-r", f"__node:={names[0]}"],
                          node=names[0])
    mpc = ros_graph.start("mpc_node", args=["--ros-args", "-r", f"__node:={names[1]}"],
                          node=names[1])
    tables = {k: _proc_net(k) for k in ("udp", "udp6", "tcp", "tcp6")}
    owned = []
    for proc in (sim, mpc):
        for inode in _socket_inodes(proc.pid):
            for kind, table in tables.items():
                if inode in table:
                    owned.append((proc.name, kind, table[inode]))
    udp = [o for o in owned if o[1].startswith("udp")]
    assert len(udp) >= 4, f"expected DDS UDP sockets, found {owned}"
    bad = [o for o in owned if not _allowed(o[2])]
    assert not bad, f"sockets off loopback: {bad}"
