"""One DDS-profile choice: quad_mpc.ros.dds.configure_dds, which env.sh applies to a shell."""

import os
import subprocess
from pathlib import Path

import pytest

from quad_mpc.ros import dds

ROOT = Path(__file__).resolve().parents[2]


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
