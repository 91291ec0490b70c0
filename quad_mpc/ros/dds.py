"""DDS confinement: every quad_mpc entry point keeps ROS 2 traffic on loopback by default.

Default Fast DDS binds UDP sockets on every interface and multicasts on all of them, and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` alone still opens sockets on external interfaces.
The packaged profile (``resources/fastdds_loopback.xml``) disables the builtin transports and
whitelists 127.0.0.1 plus shared memory.

Other choices (documented in the README and docs/architecture.md):
``QUAD_MPC_DDS_PROFILE=peers`` with ``QUAD_MPC_DDS_PEERS=ADDR[,ADDR...]`` selects the packaged
named-peers profile (``resources/fastdds_peers.xml``: UDPv4 only, unicast discovery to the named
computers, for runs split over several computers); ``QUAD_MPC_DDS_PROFILE=system`` leaves the
DDS environment exactly as the user set it; ``QUAD_MPC_DDS_PROFILE=/path/profile.xml`` selects
another profile.

:func:`configure_dds` is the one place that choice is made. ``env.sh`` applies it to a shell
through ``python -m quad_mpc.ros.dds``, which prints the same choice as shell commands::

    $ python -m quad_mpc.ros.dds
    export FASTDDS_DEFAULT_PROFILES_FILE=.../quad_mpc/ros/resources/fastdds_loopback.xml
    ...
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import re
import shlex
import sys
import tempfile
from pathlib import Path
from typing import MutableMapping, Sequence

from quad_sim.errors import QuadError

#: The variables :func:`configure_dds` may set or remove.
DDS_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE",
                 "RMW_IMPLEMENTATION", "ROS_LOCALHOST_ONLY", "ROS_AUTOMATIC_DISCOVERY_RANGE")

PROFILE_ENV = "QUAD_MPC_DDS_PROFILE"
PEERS_ENV = "QUAD_MPC_DDS_PEERS"
#: The value of QUAD_MPC_DDS_PROFILE that selects the named-peers profile.
PEERS = "peers"
_RESOURCES = Path(__file__).resolve().parent / "resources"
_PROFILE = _RESOURCES / "fastdds_loopback.xml"
_PEERS_TEMPLATE = _RESOURCES / "fastdds_peers.xml"
_PEERS_MARK = "<!-- QUAD_MPC_DDS_PEERS -->"


class DdsProfileError(QuadError, ValueError):
    """QUAD_MPC_DDS_PROFILE / QUAD_MPC_DDS_PEERS name no usable profile."""


def parse_peers(text: str) -> list[str]:
    """The peer addresses of ``QUAD_MPC_DDS_PEERS``: IPv4 unicast addresses separated by commas
    or spaces, in order, each once.

    Raises
    ------
    DdsProfileError
        Empty, or an entry that is not an IPv4 unicast address (names are not resolved: DNS
        may be slow or absent on a robot's network).

    Examples
    --------
    >>> parse_peers("192.168.1.10, 192.168.1.11")
    ['192.168.1.10', '192.168.1.11']
    """
    peers: list[str] = []
    for item in (w for w in re.split(r"[,\s]+", text) if w):
        try:
            addr = ipaddress.IPv4Address(item)
        except ValueError:
            addr = None
        if addr is None or addr.is_multicast or addr.is_unspecified or addr.is_reserved:
            raise DdsProfileError(f"{PEERS_ENV}: {item!r} is not an IPv4 unicast address "
                                  f"(give the address of every computer of the run, e.g. "
                                  f"{PEERS_ENV}=192.168.1.10,192.168.1.11)")
        if str(addr) not in peers:
            peers.append(str(addr))
    if not peers:
        raise DdsProfileError(f"{PROFILE_ENV}={PEERS} needs {PEERS_ENV}: the IPv4 address of "
                              f"every computer of the run, this one included, e.g. "
                              f"{PEERS_ENV}=192.168.1.10,192.168.1.11")
    return peers


def peers_profile(peers: Sequence[str], directory: Path | None = None) -> Path:
    """The named-peers profile (``resources/fastdds_peers.xml``) with ``peers`` filled in.

    Parameters
    ----------
    peers : sequence of str
        IPv4 addresses (see :func:`parse_peers`).
    directory : Path, optional
        Where the filled-in profile is written (default: ``quad_mpc-dds-<uid>`` in the system's
        temporary directory). Its name is a hash of its text, so every process of a run that
        names the same peers uses the same file, written once.

    Returns
    -------
    Path
        The filled-in profile.

    Examples
    --------
    >>> import tempfile
    >>> path = peers_profile(["10.0.0.1", "10.0.0.2"], Path(tempfile.mkdtemp()))
    >>> "<address>10.0.0.2</address>" in path.read_text()
    True
    """
    locators = "\n            ".join(f"<locator><udpv4><address>{p}</address></udpv4></locator>"
                                     for p in peers)
    text = _PEERS_TEMPLATE.read_text().replace(_PEERS_MARK, locators)
    folder = directory or Path(tempfile.gettempdir()) / f"quad_mpc-dds-{os.getuid()}"
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    if folder.stat().st_uid != os.getuid():   # a shared temporary directory: not someone else's
        raise DdsProfileError(f"{folder} belongs to another user; the named-peers profile is "
                              "written only into a folder of this user's")
    path = folder / f"peers-{hashlib.sha256(text.encode()).hexdigest()[:16]}.xml"
    if not path.is_file() or path.read_text() != text:
        # Written aside and renamed: processes starting together never read half a file.
        part = path.with_name(f"{path.name}.{os.getpid()}.part")
        part.write_text(text)
        os.replace(part, path)
    return path


def configure_dds(environ: MutableMapping[str, str] | None = None) -> str:
    """Select the DDS profile for this process (call before ``rclpy.init``).

    Parameters
    ----------
    environ : mapping, optional
        Environment to modify (default ``os.environ``, which also updates the C environment
        that Fast DDS reads when the first participant is created).

    Returns
    -------
    str
        The profile in use, or ``"system"`` when the user opted out.

    Raises
    ------
    FileNotFoundError
        QUAD_MPC_DDS_PROFILE names a file that does not exist.
    DdsProfileError
        QUAD_MPC_DDS_PROFILE=peers without a valid QUAD_MPC_DDS_PEERS.
    """
    env = os.environ if environ is None else environ
    choice = env.get(PROFILE_ENV, "").strip()
    if choice.lower() == "system":
        return "system"
    if choice.lower() == PEERS:
        profile = peers_profile(parse_peers(env.get(PEERS_ENV, "")))
    else:
        profile = Path(choice).expanduser() if choice else _PROFILE
    if not profile.is_file():
        raise FileNotFoundError(f"{PROFILE_ENV}={choice!r}: no such profile file (allowed: "
                                f"a profile file, {PEERS!r} with {PEERS_ENV}, or 'system')")
    env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(profile)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)  # pre-2.x Fast DDS name
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    # A discovery range/localhost-only setting would make rmw add its own transports and peers on
    # top of the profile; the profile alone is what was verified to stay on loopback.
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    return str(profile)


def shell_commands(environ: MutableMapping[str, str] | None = None) -> str:
    """The choice of :func:`configure_dds` for ``environ`` (default a copy of ``os.environ``)
    as POSIX shell commands (``export``/``unset`` lines; none for ``system``)."""
    before = dict(os.environ if environ is None else environ)
    after = dict(before)
    configure_dds(after)
    lines = []
    for name in DDS_VARIABLES:
        if name in after and after[name] != before.get(name):
            lines.append(f"export {name}={shlex.quote(after[name])}")
        elif name in before and name not in after:
            lines.append(f"unset {name}")
    return "".join(line + "\n" for line in lines)


def main() -> int:
    """``python -m quad_mpc.ros.dds``: print :func:`shell_commands` (env.sh evaluates them)."""
    try:
        sys.stdout.write(shell_commands())
    except (FileNotFoundError, DdsProfileError) as exc:
        print(f"quad_mpc: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
