"""Across hosts: one lockstep run split over two computers gives the single-host numbers bit for
bit, over the named-peers DDS profile (QUAD_MPC_DDS_PROFILE=peers).

The two computers are two network namespaces this test creates and removes, joined by a veth
pair with addresses of their own (10.213.0.1/30, 10.213.0.2/30) and no other interface than
their loopback, no route out: the simulator runs on one, the controller, the reference and the
recorder on the other. Where namespaces cannot be created (not root, no iproute2) the test
fails and says why.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import pytest

from quad_mpc.analysis import extract
from quad_mpc.bag import BagReader
from quad_mpc.ros import launch
from quad_mpc.ros.dds import PEERS, PEERS_ENV, PROFILE_ENV
from quad_mpc.ros.process import NodeProcess
from quad_mpc.scenario import Scenario
from quad_mpc.tools import reproduce

pytestmark = pytest.mark.multiprocess

SUBNET = "10.213.0.0/30"


@dataclass(frozen=True)
class Host:
    """A network namespace standing for one computer: its veth end and address."""

    netns: str
    veth: str
    address: str

    @property
    def prefix(self) -> tuple[str, ...]:
        return ("ip", "netns", "exec", self.netns)

    def ip_json(self, *args: str) -> list[dict]:
        return json.loads(_ip("-n", self.netns, "-j", *args) or "[]")

    def run(self, *argv: str) -> str:
        return subprocess.run([*self.prefix, *argv], check=True, capture_output=True,
                              text=True, timeout=30).stdout


def _ip(*args: str) -> str:
    out = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {out.stderr.strip()}")
    return out.stdout


@pytest.fixture
def two_hosts() -> Iterator[tuple[Host, Host]]:
    """Two namespaces joined by a veth pair, removed afterwards (also when the test fails)."""
    if shutil.which("ip") is None:
        pytest.fail("the two-host test needs iproute2's `ip` to create network namespaces "
                    "(apt-get install iproute2); it cannot run here")
    if os.geteuid() != 0:
        pytest.fail("the two-host test needs root (CAP_SYS_ADMIN, CAP_NET_ADMIN) to create "
                    "network namespaces with `ip netns add`; it cannot run as uid "
                    f"{os.geteuid()}")
    tag = f"qm{os.getpid() % 100000}"
    sim = Host(f"{tag}-sim", f"{tag}s", "10.213.0.1")
    ctl = Host(f"{tag}-ctl", f"{tag}c", "10.213.0.2")
    try:
        for h in (sim, ctl):
            _ip("netns", "add", h.netns)
            # IPv4 only: no link-local IPv6 (router solicitations) on the link either.
            for key in ("all", "default"):
                _ip("netns", "exec", h.netns, "sysctl", "-qw",
                    f"net.ipv6.conf.{key}.disable_ipv6=1")
        # Both ends are made inside their namespaces: no interface ever appears on this host.
        _ip("link", "add", sim.veth, "netns", sim.netns, "type", "veth", "peer", "name",
            ctl.veth, "netns", ctl.netns)
        for h in (sim, ctl):
            _ip("-n", h.netns, "addr", "add", f"{h.address}/30", "dev", h.veth)
            _ip("-n", h.netns, "link", "set", "lo", "up")
            _ip("-n", h.netns, "link", "set", h.veth, "up")
    except RuntimeError as exc:
        for h in (sim, ctl):
            subprocess.run(["ip", "netns", "del", h.netns], capture_output=True)
        pytest.fail(f"cannot create the two hosts' network namespaces: {exc}")
    try:
        yield sim, ctl
    finally:
        for h in (sim, ctl):
            subprocess.run(["ip", "netns", "del", h.netns], capture_output=True)


def _confined(host: Host) -> None:
    """The host has its loopback and its veth end only, and routes to its /30 only."""
    links = {link["ifname"] for link in host.ip_json("link")}
    assert links == {"lo", host.veth}, links
    routes = {r["dst"] for r in host.ip_json("-4", "route")}
    assert routes == {SUBNET}, routes       # no default route: nothing reaches any other address
    assert not host.ip_json("-6", "route"), "IPv6 routes in the namespace"


def _udp_sockets(host: Host) -> list[tuple[str, str]]:
    """(local, peer) address of every UDP socket in the namespace (``ss -uan``)."""
    rows = host.run("ss", "-H", "-uan").splitlines()
    return [(cols[3].rsplit(":", 1)[0], cols[4].rsplit(":", 1)[0])
            for cols in (r.split() for r in rows) if len(cols) >= 5]


def _ours(addr: str) -> bool:
    return addr in ("0.0.0.0", "*", "10.213.0.1", "10.213.0.2") or addr.startswith("127.")


def _counters(host: Host) -> dict:
    return host.ip_json("-s", "link", "show", "dev", host.veth)[0]["stats64"]


def test_a_run_split_over_two_hosts_is_the_single_host_run(two_hosts, tmp_path):
    sim_host, ctl_host = two_hosts
    for h in two_hosts:
        _confined(h)
    scenario = reproduce.variant(Scenario.load("circle"), "circle_fast_two_hosts", "fast", 0.1,
                                 duration=2.0)
    bag_dir, logs = tmp_path / "bag", tmp_path / "logs"
    env = {PROFILE_ENV: PEERS, PEERS_ENV: f"{sim_host.address},{ctl_host.address}"}
    procs: dict[str, NodeProcess] = {}
    sockets: dict[str, set] = {h.netns: set() for h in two_hosts}
    failed = True
    try:
        for name, run in launch.processes(scenario, bag_dir).items():   # the simulator last
            host = sim_host if name == "sim_node" else ctl_host
            procs[name] = NodeProcess(run.exe, logs, params=run.params, args=run.args, env=env,
                                      prefix=host.prefix)
        deadline = time.monotonic() + 120
        while procs["sim_node"].alive():
            assert time.monotonic() < deadline, "the split run did not end within 120 s"
            for h in two_hosts:
                sockets[h.netns].update(_udp_sockets(h))
            time.sleep(0.5)
        failed = False
    finally:
        codes = launch.stop_nodes(procs, failed, bag_dir)
    logs_text = {n: p.last_lines(5) for n, p in procs.items()}
    assert all(c == 0 for c in codes.values()), (codes, logs_text)

    # Bit for bit the same scenario flown on this host (loopback profile), every message kept.
    single = launch.run_ros(scenario, tmp_path / "single", timeout=180)
    assert single.ok, single.exit_codes
    split, alone = extract(bag_dir), extract(single.bag_dir)
    # /diagnostics goes at 1 Hz of wall time: its count follows how long each run took.
    counts = [{t: n for t, n in BagReader(d).counts.items() if t != "/diagnostics"}
              for d in (bag_dir, single.bag_dir)]
    assert counts[0] == counts[1]
    assert split.states.shape == alone.states.shape, (split.states.shape, alone.states.shape)
    assert np.array_equal(split.t_ns, alone.t_ns)
    assert np.array_equal(split.controls, alone.controls)
    assert np.array_equal(split.states, alone.states)
    assert np.linalg.norm(split.states[-1, :3] - split.states[0, :3]) > 0.1   # it flew

    # The lockstep traffic crossed the link, each measurement one way and each control back,
    # and none of it was multicast (discovery too went by unicast to the named peers).
    link = {h.netns: _counters(h) for h in two_hosts}
    for stats in link.values():
        assert stats["rx"]["packets"] >= scenario.n_steps, link
        assert stats["rx"]["multicast"] == 0, link
    # Every UDP socket of the run was on loopback or the namespaces' own addresses.
    assert all(sockets.values()), sockets
    strays = [(ns, s) for ns, found in sockets.items() for s in found
              if not (_ours(s[0]) and _ours(s[1]))]
    assert not strays, strays


def test_a_node_without_peers_is_one_line_and_exit_code_2(ros_graph):
    proc = ros_graph.start("sim_node", env={PROFILE_ENV: PEERS, PEERS_ENV: "robot.local"},
                           ready=False)      # it exits at once
    code = proc.wait(60)
    out, err = proc.output()
    assert code == 2, out + err
    assert err.strip() == ("sim_node: QUAD_MPC_DDS_PEERS: 'robot.local' is not an IPv4 unicast "
                           "address (give the address of every computer of the run, e.g. "
                           "QUAD_MPC_DDS_PEERS=192.168.1.10,192.168.1.11)"), err
