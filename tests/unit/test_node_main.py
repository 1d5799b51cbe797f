# SPDX-License-Identifier: Apache-2.0
"""The node executables (`ros2 run railslip controller`, simulator, recorder, can_gateway,
ros2_control_adapter) on a bad command line: one line on stderr naming the problem, exit code 2.
Before: a --params-file that does not exist gave rcl's RCLError traceback (exit 1), and an argument
outside --ros-args (a typo, `controller --param-file x.yaml`) was ignored and the node ran with its
defaults. And a signal that shuts the context down while the node counts its subscribers (the
simulator waiting for a controller) ended in a "publisher's context is invalid" traceback, exit 1.

No DDS: the command line is refused before rclpy starts a participant."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError

from railslip_msgs_py.ros import node_main

REPO = Path(__file__).resolve().parents[2]

NODES = {
    "controller": "railslip_control.ros.controller_node",
    "simulator": "railslip_sim.ros.simulator_node",
    "recorder": "railslip_msgs_py.ros.recorder_node",
    "can_gateway": "railslip_msgs_py.ros.can_gateway_node",
    "ros2_control_adapter": "railslip_msgs_py.ros.ros2_control_adapter",
}


def _run_all(extra: list[str]) -> dict[str, subprocess.CompletedProcess]:
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    procs = {name: subprocess.Popen([sys.executable, "-m", module, *extra], env=env, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for name, module in NODES.items()}
    out = {}
    for name, proc in procs.items():
        try:
            stdout, stderr = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
        out[name] = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    return out


def _one_line(name: str, result: subprocess.CompletedProcess, *words: str) -> None:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (name, result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr, (name, result.stderr)
    assert len(lines) == 1, (name, lines)
    assert lines[0].startswith(f"{name}: error: "), (name, lines)
    for word in words:
        assert word in lines[0], (name, word, lines)


def test_a_missing_parameter_file_is_one_line_and_exit_2(tmp_path):
    missing = tmp_path / "no_such_file.yaml"
    for name, result in _run_all(["--ros-args", "--params-file", str(missing)]).items():
        _one_line(name, result, "cannot read parameter file", str(missing), "No such file")


def test_an_argument_outside_ros_args_is_refused(tmp_path):
    for name, result in _run_all(["--param-file", "x.yaml"]).items():
        _one_line(name, result, "unrecognized arguments: --param-file x.yaml", "--ros-args")


def test_a_ros_argument_rcl_does_not_know_or_cannot_parse_is_one_line_and_exit_2():
    """Inside --ros-args: a flag rcl does not know (rclpy's UnknownROSArgsError, a typo of --params-file)
    and a rule it cannot parse (RCLError, after rcl's own "Failed to parse global arguments" log line,
    which is held back). Before, the first was a traceback with exit 1 and the second two lines."""
    for name, result in _run_all(["--ros-args", "--param-file", "x.yaml"]).items():
        _one_line(name, result, "unknown ROS arguments", "--param-file")
    for name, result in _run_all(["--ros-args", "-p", "bad"]).items():
        _one_line(name, result, "invalid ROS arguments", "-p bad")


@pytest.mark.parametrize(("argv", "only", "problem"), [
    (["p", "--ros-args", "--params-file", "{cfg}", "-p", "law:=theorem3"], True, None),
    (["p", "--ros-args", "-r", "__ns:=/bogie1", "--params-file", "{cfg}", "--", "--ros-args", "-p", "a:=1"], True, None),
    (["p", "--out", "x", "--ros-args", "--params-file", "{cfg}"], False, None),  # the player's own options
    (["p", "--out", "x"], True, "unrecognized arguments: --out x"),
    (["p", "--ros-args", "--params-file", "{cfg}", "--", "stray"], True, "unrecognized arguments: stray"),
    (["p", "--ros-args", "--params-file", "{missing}"], False, "cannot read parameter file {missing}"),
    (["p", "--ros-args", "--params-file", "{dir}"], True, "cannot read parameter file {dir}"),
    (["--ros-args", "-p", "autostart:=false"], True, None),  # an args= list without the program, as rcl takes it
    (["--ros-args", "--params-file", "{missing}"], True, "cannot read parameter file {missing}"),
])
def test_command_line_problem(tmp_path, argv, only, problem):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("/**:\n  ros__parameters: {}\n")
    names = {"cfg": cfg, "missing": tmp_path / "missing.yaml", "dir": tmp_path}
    argv = [a.format(**names) for a in argv]
    found = node_main.command_line_problem(argv, only)
    if problem is None:
        assert found is None
    else:
        assert found is not None and found.startswith(problem.format(**names)), found


class _FakeNode:
    destroyed = False

    def destroy_node(self) -> None:
        self.destroyed = True


def test_a_shutdown_during_a_call_on_the_node_is_a_quiet_exit_0():
    rclpy.init(args=["test_node_main"])
    node = _FakeNode()

    def spin(n):  # the signal handler shut the context down while the node counted its subscribers
        rclpy.shutdown()
        raise RCLError("failed to get subscription count: publisher's context is invalid")

    assert node_main.run_node("railslip_simulator", lambda: node, spin=spin) == 0
    assert node.destroyed


def test_an_rcl_error_with_the_context_up_is_not_swallowed():
    rclpy.init(args=["test_node_main"])
    node = _FakeNode()

    def spin(n):
        raise RCLError("a real failure")

    try:
        with pytest.raises(RCLError, match="a real failure"):
            node_main.run_node("railslip_simulator", lambda: node, spin=spin)
    finally:
        rclpy.try_shutdown()
    assert node.destroyed


def test_help_gives_the_usage_and_exit_0():
    """`ros2 run railslip controller --help`: the usage (ROS arguments only) and where the
    parameters are, exit 0 (with the stray-argument check alone it was refused as an error)."""
    for name, result in _run_all(["--help"]).items():
        assert result.returncode == 0, (name, result.returncode, result.stderr[-2000:])
        assert result.stdout.startswith(f"usage: {name} [--ros-args"), (name, result.stdout)
        assert "docs/parameters.md" in result.stdout and "Traceback" not in result.stderr
