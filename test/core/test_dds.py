"""DDS profile choice (quad_mpc.ros.dds): the loopback default, the named-peers profile filled
from QUAD_MPC_DDS_PEERS, one-line errors for bad choices (ROS-free: no participant is made)."""

from __future__ import annotations

import doctest
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from quad_mpc.ros import dds
from quad_mpc.ros.dds import (PEERS_ENV, PROFILE_ENV, DdsProfileError, configure_dds,
                              parse_peers, peers_profile)

ROOT = Path(__file__).resolve().parents[2]

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_examples_in_the_docstrings_run():
    assert doctest.testmod(dds).failed == 0


def test_the_default_is_the_loopback_profile():
    env = {"ROS_LOCALHOST_ONLY": "1"}
    profile = Path(configure_dds(env))
    assert profile.name == "fastdds_loopback.xml" and profile.is_file()
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(profile)
    assert "ROS_LOCALHOST_ONLY" not in env


def test_peers_profile_names_the_peers_over_udp_only(tmp_path, monkeypatch):
    monkeypatch.setattr(dds.tempfile, "gettempdir", lambda: str(tmp_path))
    env = {PROFILE_ENV: "peers", PEERS_ENV: "192.168.7.10, 192.168.7.11 192.168.7.10"}
    path = configure_dds(env)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == path
    assert path.startswith(str(tmp_path))
    root = ET.parse(path).getroot()
    peers = [a.text for a in root.iterfind(".//d:initialPeersList/d:locator/d:udpv4/d:address",
                                           NS)]
    assert peers == ["192.168.7.10", "192.168.7.11"]
    assert [t.text for t in root.iterfind(".//d:transport_descriptor/d:type", NS)] == ["UDPv4"]
    assert root.find(".//d:useBuiltinTransports", NS).text == "false"      # no SHM, no builtin
    # A unicast metatraffic locator of its own: Fast DDS then opens no multicast one.
    assert root.find(".//d:metatrafficUnicastLocatorList/d:locator/d:udpv4", NS) is not None
    assert root.find(".//d:metatrafficMulticastLocatorList", NS) is None
    # The same peers give the same file; other peers another one.
    assert configure_dds(dict(env)) == path
    assert configure_dds({PROFILE_ENV: "PEERS", PEERS_ENV: "192.168.7.12"}) != path


def test_peers_profile_times_discovery_as_the_loopback_profile():
    def timing(path):
        root = ET.parse(path).getroot()
        return [[(e.tag, (e.text or "").strip()) for e in root.find(f".//d:{tag}", NS).iter()]
                for tag in ("discovery_config", "data_writer")]
    assert timing(peers_profile(["10.0.0.1"])) == timing(configure_dds({}))


@pytest.mark.parametrize("value,match", [
    ("", "needs QUAD_MPC_DDS_PEERS"), (" , ", "needs QUAD_MPC_DDS_PEERS"),
    ("robot.local", "'robot.local' is not an IPv4 unicast address"),
    ("10.0.0.1,239.255.0.1", "'239.255.0.1' is not an IPv4 unicast"),
    ("0.0.0.0", "is not an IPv4"), ("10.0.0.256", "is not an IPv4"), ("::1", "is not an IPv4")])
def test_bad_peers_are_one_clear_error(value, match):
    with pytest.raises(DdsProfileError, match=match) as info:
        configure_dds({PROFILE_ENV: "peers", PEERS_ENV: value})
    assert "\n" not in str(info.value) and isinstance(info.value, ValueError)


def test_a_missing_profile_file_says_what_is_allowed(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such profile file .*'peers'.*'system'"):
        configure_dds({PROFILE_ENV: str(tmp_path / "nope.xml")})


def test_parse_peers_keeps_order_and_drops_repeats():
    assert parse_peers("10.0.0.2,10.0.0.1\t10.0.0.2") == ["10.0.0.2", "10.0.0.1"]


def test_the_profile_is_never_written_into_another_users_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(dds.os, "getuid", lambda: tmp_path.stat().st_uid + 1)
    with pytest.raises(DdsProfileError, match="belongs to another user"):
        peers_profile(["10.0.0.1"], tmp_path)


def test_shell_commands_say_what_configure_dds_does():
    env = {"ROS_LOCALHOST_ONLY": "1", "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    chosen = dict(env)
    dds.configure_dds(chosen)
    text = dds.shell_commands(env)
    profile = chosen["FASTDDS_DEFAULT_PROFILES_FILE"]
    assert text.splitlines() == [f"export FASTDDS_DEFAULT_PROFILES_FILE={profile}",
                                 f"export FASTRTPS_DEFAULT_PROFILES_FILE={profile}",
                                 "unset ROS_LOCALHOST_ONLY"]
    assert env == {"ROS_LOCALHOST_ONLY": "1", "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert dds.shell_commands({dds.PROFILE_ENV: "system", "ROS_LOCALHOST_ONLY": "1"}) == ""
    with pytest.raises(FileNotFoundError, match="no such profile file"):
        dds.shell_commands({dds.PROFILE_ENV: "/nonexistent/profile.xml"})


@pytest.mark.parametrize("choice", ["", "system"])
def test_env_sh_applies_the_same_choice(choice):
    base = {k: v for k, v in os.environ.items() if k not in dds.DDS_VARIABLES}
    base.update({dds.PROFILE_ENV: choice, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    names = " ".join(dds.DDS_VARIABLES)
    out = subprocess.run(
        ["bash", "-c", f'source env.sh >/dev/null && for n in {names}; do '
         'echo "$n=${!n-<unset>}"; done'],
        cwd=ROOT, env=base, capture_output=True, text=True, check=True, timeout=60)
    expected = dict(base)
    dds.configure_dds(expected)
    assert out.stdout.splitlines() == [f"{n}={expected.get(n, '<unset>')}"
                                       for n in dds.DDS_VARIABLES]
