# SPDX-License-Identifier: Apache-2.0
"""When the hot loop does its period's work (railslip_msgs_py/ros/hot_path.py): right after an
input sample, or ``grace_s`` after it fell due when none comes; /clock alone is not an input; the
executor (0.2-0.3 ms a poll here) is polled every ``executor_period_s``, not every tick. Judged on
the loop's own deadlines (set in the test), not on wall-time bounds."""

import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_harness import next_domain_id

from railslip_msgs_py.ros.hot_path import HotLoop


@pytest.fixture
def loop():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = rclpy.create_node("hot_loop_schedule", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    ticks, polls = [], []
    hot = HotLoop(node, executor, lambda: (), 0.01, on_period=lambda: ticks.append(time.monotonic_ns()),
                  grace_s=0.002, executor_period_s=0.05)
    poll = executor.wait_for_ready_callbacks

    def counted(*args, **kwargs):
        polls.append(time.monotonic_ns())
        return poll(*args, **kwargs)

    executor.wait_for_ready_callbacks = counted
    yield hot, ticks, polls
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


def test_due_work_waits_for_a_sample_within_its_grace(loop):
    """The rule at given instants (a loaded machine may stop this process for longer than the
    grace between two statements: the times are set, not read)."""
    hot, _, _ = loop
    now = time.monotonic_ns()
    hot._next_ns = now - 1_000_000  # due 1 ms ago, within the 2 ms grace
    hot.last_hot = 0
    assert not hot.ready_to_serve(now)  # no sample yet: wait for it
    assert hot._wait_ns(now) == 1_000_000  # ... until the grace ends
    assert hot.ready_to_serve(now + 1_000_000)  # the grace is over: without a sample
    hot.last_hot = 1
    assert hot.ready_to_serve(now)  # a sample just answered: now
    hot._next_ns = now - 3_000_000  # due 3 ms ago: past the grace, with or without a sample
    hot.last_hot = 0
    assert hot.ready_to_serve(now)
    hot._next_ns = now + 5_000_000  # not due: never
    hot.last_hot = 1
    assert not hot.ready_to_serve(now)
    assert hot._wait_ns(now) == 5_000_000


def test_the_executor_is_polled_every_executor_period_not_every_tick(loop):
    hot, ticks, polls = loop
    for _ in range(5):  # five due ticks in a row
        hot._next_ns = time.monotonic_ns()
        hot.serve()
    assert len(ticks) == 5 and len(polls) == 1  # the first tick polled it; the next poll is 50 ms away
    hot._next_executor_ns = time.monotonic_ns()  # its period has passed
    hot._next_ns = time.monotonic_ns()
    hot.serve()
    assert len(ticks) == 6 and len(polls) == 2


@pytest.fixture
def pair():
    """A node whose hot loop waits on ``hot_input`` (a Float64 subscription in HotCallbackGroup, the
    values it got in ``got``) and a source node beside it, in one context of their own."""
    from std_msgs.msg import Float64

    from railslip_msgs_py.ros.hot_path import HotCallbackGroup

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = rclpy.create_node("hot_loop_node", context=context)
    source = rclpy.create_node("hot_loop_source", context=context)
    got = []
    sub = node.create_subscription(Float64, "hot_input", lambda m: got.append(m.data), 10,
                                   callback_group=HotCallbackGroup())
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    hot = HotLoop(node, executor, lambda: (sub,), 0.01)
    pub = source.create_publisher(Float64, "hot_input", 10)
    try:
        yield node, source, hot, pub, got
    finally:
        executor.shutdown()
        node.destroy_node()
        source.destroy_node()
        rclpy.shutdown(context=context)


def matched(*publishers, timeout_s: float = 10.0) -> float:
    """Wait until every publisher has its subscriber; the deadline the test's waits share."""
    end = time.monotonic() + timeout_s
    while any(p.get_subscription_count() < 1 for p in publishers) and time.monotonic() < end:
        time.sleep(0.01)
    return end


def test_clock_alone_is_not_a_sample_answered(pair):
    """The hot loop also takes /clock (use_sim_time): a wait that handed over /clock alone leaves
    the due work waiting for the input sample that follows it."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    node, source, hot, input_pub, got = pair
    node.create_subscription(Clock, "/clock", lambda m: got.append("clock"), 10)
    hot.serve_clock()
    clock_pub = source.create_publisher(Clock, "/clock", 10)
    end = matched(clock_pub, input_pub)
    clock_pub.publish(Clock())
    while "clock" not in got and time.monotonic() < end:
        hot.wait_once(100_000_000)
    assert got == ["clock"] and hot.last_hot == 0
    input_pub.publish(Float64(data=1.0))
    while 1.0 not in got and time.monotonic() < end:
        hot.wait_once(100_000_000)
    assert got == ["clock", 1.0] and hot.last_hot == 1


def test_each_period_takes_what_is_queued_on_a_hot_subscription_although_no_wait_reported_it(pair):
    """A sample whose wake-up a wait missed is not left in the reader: each period's work first
    takes what is queued on the hot subscriptions (seen once under load: the controller's wait
    never reported a drive_state sample and lockstep stood still). Here no wait runs after the
    publish at all; only the period's work does, and it takes the sample, counted as rescued."""
    from std_msgs.msg import Float64

    _, _, hot, pub, got = pair
    end = matched(pub)
    assert hot.wait_once(0) == 0  # the loop's wait set holds the subscription; nothing queued
    pub.publish(Float64(data=2.5))
    while not got and time.monotonic() < end:
        hot.serve()  # the period's work only: never a wait
        time.sleep(0.005)
    assert got == [2.5] and hot.rescued == 1 and hot.taken == 1
    assert hot.rescue() == 0  # taken once
