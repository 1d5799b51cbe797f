# SPDX-License-Identifier: Apache-2.0
"""The body of a railslip executable's ``main``: make the node, run it, leave cleanly.

One place for what every node does on the way out: Ctrl-C / an external shutdown end it quietly
(exit 0), a ``SystemExit`` from the node (bad parameters) prints ``<name>: <reason>`` on stderr and
exits 2, and the node is closed (``close``), destroyed and the context shut down in every case.
The caller starts rclpy with :func:`init` (its arguments, e.g. signal handling, differ between nodes).
"""

from __future__ import annotations

import sys
from typing import Callable, TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

N = TypeVar("N", bound=Node)


def init(**kwargs) -> None:
    """``rclpy.init(**kwargs)`` with railslip's Fast DDS defaults set first
    (:func:`railslip_msgs_py.ros.qos.use_shipped_dds_profile`: the participant reads them when it
    is created). Every railslip process that starts rclpy does it here."""
    from railslip_msgs_py.ros.qos import use_shipped_dds_profile

    use_shipped_dds_profile()
    rclpy.init(**kwargs)


def run_node(name: str, make_node: Callable[[], N], spin: Callable[[N], object] = rclpy.spin,
             close: Callable[[N], object] | None = None) -> int:
    """Run ``spin(make_node())``; returns the exit code (0, or 2 when the node refused to start)."""
    node = None
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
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
