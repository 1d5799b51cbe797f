# SPDX-License-Identifier: Apache-2.0
"""The body of a railslip executable's ``main``: make the node, run it, leave cleanly.

One place for what every node does on the way out: Ctrl-C / an external shutdown end it quietly
(exit 0, also when the shutdown interrupts a call on the node's entities), a ``SystemExit`` from the
node (bad parameters) prints ``<name>: <reason>`` on stderr and exits 2, and the node is closed
(``close``), destroyed and the context shut down in every case. The caller starts rclpy with
:func:`init` (its arguments, e.g. signal handling, differ between nodes).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Callable, NoReturn, TypeVar

import rclpy
import rclpy.logging
from rclpy._rclpy_pybind11 import RCLError, UnknownROSArgsError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

N = TypeVar("N", bound=Node)


def init(*, ros_args_only: str | None = None, **kwargs) -> None:
    """``rclpy.init(**kwargs)`` with railslip's Fast DDS defaults set first
    (:func:`railslip_msgs_py.ros.qos.use_shipped_dds_profile`: the participant reads them when it
    is created). Every railslip process that starts rclpy does it here.

    Bad command lines end the process with one line on stderr and exit code 2, not rcl's traceback:
    a ``--params-file`` that cannot be read, ROS arguments rcl refuses and, for an executable that
    takes only ROS arguments (``ros_args_only``: its name), any argument outside ``--ros-args``."""
    from railslip_msgs_py.ros.qos import use_shipped_dds_profile

    argv = list(sys.argv if kwargs.get("args") is None else kwargs["args"])
    name = ros_args_only or Path(argv[0] if argv and not argv[0].startswith("-") else "railslip").name
    if ros_args_only is not None and any(a in ("-h", "--help") for a in _own_args(argv)):
        print(f"usage: {ros_args_only} [--ros-args [--params-file FILE] [-p NAME:=VALUE] [-r __ns:=/NS] ...]\n"
              f"A ROS 2 node; it takes ROS arguments only. Its parameters: docs/parameters.md "
              f"(ros2 param describe on a running node).")
        raise SystemExit(0)
    problem = command_line_problem(argv, ros_args_only is not None)
    if problem:
        _refuse(name, problem)
    use_shipped_dds_profile()
    # rcl logs "Failed to parse global arguments" on stderr before it raises: our one line says it
    before = rclpy.logging.get_logger_level("rcl")
    rclpy.logging.set_logger_level("rcl", rclpy.logging.LoggingSeverity.FATAL)
    problem = None
    try:
        rclpy.init(**kwargs)
    except UnknownROSArgsError as exc:  # a flag inside --ros-args that rcl does not know (--param-file)
        problem = (f"unknown ROS arguments: {_rcl_reason(exc)} (known: --params-file FILE, -p NAME:=VALUE, "
                   "-r FROM:=TO, --log-level LEVEL, ...)")
    except RCLError as exc:
        problem = f"invalid ROS arguments: {_rcl_reason(exc)}"
    finally:  # as it was, unless the command line set it (--log-level rcl:=LEVEL)
        if problem or not any(a.startswith("rcl:=") for a in argv):
            rclpy.logging.set_logger_level("rcl", before)
    if problem:
        _refuse(name, problem)


def _split(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the arguments outside ``--ros-args`` sections, the ``--params-file`` paths inside them). ``argv[0]``
    is the program, as in ``sys.argv``, unless it is an option (an ``args=`` list without one, as rcl takes it)."""
    own, files, in_ros, expect_file = [], [], False, False
    for arg in argv[1:] if argv and not argv[0].startswith("-") else argv:
        if expect_file:
            files.append(arg)
            expect_file = False
        elif arg == "--ros-args":
            in_ros = True
        elif in_ros and arg == "--":
            in_ros = False
        elif in_ros:
            expect_file = arg == "--params-file"
        else:
            own.append(arg)
    return own, files


def _own_args(argv: list[str]) -> list[str]:
    return _split(argv)[0]


def command_line_problem(argv: list[str], ros_args_only: bool) -> str | None:
    """Why ``argv`` (``argv[0]`` the program) cannot start a node, or None: an unreadable
    ``--params-file`` inside ``--ros-args``; with ``ros_args_only``, an argument outside ``--ros-args``."""
    own, files = _split(argv)
    for path in files:
        try:
            with open(path, "rb"):
                pass
        except OSError as exc:
            return f"cannot read parameter file {path}: {exc.strerror or exc}"
    if ros_args_only and own:
        return (f"unrecognized arguments: {' '.join(own)} (this executable takes only ROS arguments, "
                "after --ros-args: --params-file FILE, -p NAME:=VALUE, -r __ns:=/NS)")
    return None


def _rcl_reason(exc: Exception) -> str:
    """rcl's message without its source locations (``, at /project/src/...c:271``)."""
    return re.sub(r",? at /\S+:\d+", "", str(exc)).strip()


def _refuse(name: str, reason: str) -> NoReturn:
    print(f"{name}: error: {reason}", file=sys.stderr)
    raise SystemExit(2)


def run_node(name: str, make_node: Callable[[], N], spin: Callable[[N], object] = rclpy.spin,
             close: Callable[[N], object] | None = None) -> int:
    """Run ``spin(make_node())``; returns the exit code (0, or 2 when the node refused to start)."""
    node = None
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # rclpy's signal handler shuts the context down at once; a call under way on the node's
        # entities (a node waiting for its subscribers counts them) then fails with "context is
        # invalid": that is the signal's shutdown, not an error
        if rclpy.ok():
            raise
    except SystemExit as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            if close is not None:
                close(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
