"""The executables behave like tools: --help, misplaced and unknown parameters, bad values.

Every case runs the installed executable in an empty working directory and checks the exit
code, that the error is one line without a traceback, and that no file was created.
"""

from __future__ import annotations

import subprocess

import pytest

from quad_mpc.ros.process import executable

pytestmark = pytest.mark.multiprocess

NODES = ["sim_node", "mpc_node", "reference_node", "recorder_node"]
TOOLS = ["replay", "analyze", "reproduce"]


def _run(name, args, cwd, timeout=60):
    out = subprocess.run([executable(name), *args], capture_output=True, text=True,
                         timeout=timeout, cwd=cwd)
    assert "Traceback" not in out.stdout + out.stderr, out.stderr
    assert list(cwd.iterdir()) == [], f"{name} {args} created {list(cwd.iterdir())}"
    return out


@pytest.mark.parametrize("name", NODES + TOOLS)
def test_help_prints_usage_and_leaves_no_files(name, tmp_path):
    out = _run(name, ["--help"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert "usage" in out.stdout.lower()


@pytest.mark.parametrize("name", NODES)
def test_node_help_lists_parameters_with_defaults_ranges_and_topics(name, tmp_path):
    out = _run(name, ["-h"], tmp_path).stdout
    assert "Parameters" in out and "Topics:" in out and "default" in out
    if name == "mpc_node":
        assert "mpc.N  rw  default 30  range [1, 1000]" in out
        assert "[s]" in out and "mpc.soft_limits.phi" in out
    if name == "sim_node":
        assert "/quad/measurement" in out and "control_period  ro" in out


@pytest.mark.parametrize("name,args,match", [
    ("sim_node", ["-p", "duration:=1.0"], "-p must come after --ros-args"),
    ("mpc_node", ["duration:=1.0"], "parameters go after --ros-args -p"),
    ("recorder_node", ["--params-file", "x.yaml"], "--params-file must come after"),
])
def test_ros_arguments_outside_ros_args_exit_2(name, args, match, tmp_path):
    out = _run(name, args, tmp_path)
    assert out.returncode == 2 and match in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


@pytest.mark.parametrize("name,param,closest", [
    ("sim_node", "durration:=1.0", "duration"),                # misspelled
    ("mpc_node", "mpc.soft_penaly:=3.0", "mpc.soft_penalty"),
    ("reference_node", "sample_dtt:=0.1", "sample_dt"),
    ("recorder_node", "output:=x", "output_dir"),
    ("sim_node", "mpc.N:=10", "not a parameter of sim_node"),   # another node's parameter
])
def test_unknown_parameter_exits_2_naming_the_closest(name, param, closest, tmp_path):
    out = _run(name, ["--ros-args", "-p", param], tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "is not a parameter" in lines[0] and closest in lines[0], lines


@pytest.mark.parametrize("name,param,match", [
    ("sim_node", "duration:=-1.0", "duration"),
    ("sim_node", "mode:=fast", "mode"),
    ("mpc_node", "mpc.N:=0", "mpc.N"),
    ("mpc_node", "mpc.N:=abc", "mpc.N"),
    ("mpc_node", "mpc.input_weights:=[1.0, 2.0]", "mpc.input_weights"),
    ("sim_node", "output_period:=0.03", "must divide"),
    ("reference_node", "trajectory.radius:=-2.0", "radius"),
    ("recorder_node", "compression:=rar", "compression"),
])
def test_wrong_value_exits_2_with_one_line_and_records_nothing(name, param, match, tmp_path):
    out = _run(name, ["--ros-args", "-p", param], tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = [ln for ln in out.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and match in lines[0], lines


@pytest.mark.parametrize("text,match", [
    ("/**:\n  ros__parameters: [1, 2\n", "invalid YAML"),
    ("mpc:\n  N: 30\n", "not a ROS params file"),          # a preset, not a params file
    (None, "No such file"),
])
def test_bad_params_file_exits_2(text, match, tmp_path):
    path = tmp_path / "p" / "bad.yaml"
    if text is not None:
        path.parent.mkdir()
        path.write_text(text)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out = _run("sim_node", ["--ros-args", "--params-file", str(path)], cwd)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and match in out.stderr, out.stderr


def test_structured_value_in_p_exits_2_pointing_at_nested_parameters(tmp_path):
    out = _run("reference_node", ["--ros-args", "-p",
                                  "trajectory.params_yaml:={radius: 2.0}"], tmp_path)
    assert out.returncode == 2 and "nested parameters" in out.stderr


def test_a_value_of_the_wrong_type_is_one_short_line(tmp_path):
    out = _run("mpc_node", ["--ros-args", "-p", "mpc.N:=abc"], tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert out.stderr.strip() == ("mpc_node: mpc.N: expected an integer, got 'abc'; "
                                  "allowed: [1, 1000]")
