"""DDS confinement: every quad_mpc entry point keeps ROS 2 traffic on loopback by default.

Default Fast DDS binds UDP sockets on every interface and multicasts on all of them, and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` alone still opens sockets on external interfaces.
The packaged profile (``resources/fastdds_loopback.xml``) disables the builtin transports and
whitelists 127.0.0.1 plus shared memory.

Opt-out (documented in the README): ``QUAD_MPC_DDS_PROFILE=system`` leaves the DDS environment
exactly as the user set it; ``QUAD_MPC_DDS_PROFILE=/path/profile.xml`` selects another profile.

:func:`configure_dds` is the one place that choice is made. ``env.sh`` applies it to a shell
through ``python -m quad_mpc.ros.dds``, which prints the same choice as shell commands::

    $ python -m quad_mpc.ros.dds
    export FASTDDS_DEFAULT_PROFILES_FILE=.../quad_mpc/ros/resources/fastdds_loopback.xml
    ...
"""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path
from typing import MutableMapping

#: The variables :func:`configure_dds` may set or remove.
DDS_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE",
                 "RMW_IMPLEMENTATION", "ROS_LOCALHOST_ONLY", "ROS_AUTOMATIC_DISCOVERY_RANGE")

PROFILE_ENV = "QUAD_MPC_DDS_PROFILE"
_PROFILE = Path(__file__).resolve().parent / "resources" / "fastdds_loopback.xml"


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
    """
    env = os.environ if environ is None else environ
    choice = env.get(PROFILE_ENV, "").strip()
    if choice.lower() == "system":
        return "system"
    profile = Path(choice).expanduser() if choice else _PROFILE
    if not profile.is_file():
        raise FileNotFoundError(f"{PROFILE_ENV}={choice!r}: no such profile file")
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
    except FileNotFoundError as exc:
        print(f"quad_mpc: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
