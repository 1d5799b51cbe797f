# SPDX-License-Identifier: Apache-2.0
"""Fewer waitables for the nodes on the 1 kHz path.

rclpy's SingleThreadedExecutor rebuilds its wait set on every ``spin_once``, at a cost per entity:
each publisher and subscription brings two QoS event handlers by default (incompatible QoS,
incompatible type), each node seven services (six for parameters, one for type descriptions).
On the hot nodes only what is used is kept: no event handler on publishers, on input
subscriptions only the incompatible-QoS warning (a best-effort gateway against a reliable
subscription is the mistake worth a warning), no type-description service. Measured in
tests/bench/bench_dds_lockstep.py (docs/benchmarks.md).
"""

from __future__ import annotations

import ctypes
import gc
import time
from contextlib import ExitStack

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.event_handler import PublisherEventCallbacks, QoSRequestedIncompatibleQoSInfo, SubscriptionEventCallbacks
from rclpy.parameter import Parameter
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, ShutdownException, TimeoutException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import qos_policy_name_from_kind
from rclpy.subscription import Subscription

TIMER_SLACK_NS = 1_000  # the hot loop thread's timer slack [ns]
PR_SET_TIMERSLACK = 29  # linux/prctl.h

# Node(parameter_overrides=...): no ~/get_type_description service on a hot node (a full ROS install's
# `ros2 interface` tools still find the types from the other nodes and the installed packages)
NO_TYPE_DESCRIPTION_SERVICE = [Parameter("start_type_description_service", value=False)]


def quiet_publisher() -> PublisherEventCallbacks:
    """No QoS event handler on this publisher (the subscriber side reports incompatibilities)."""
    return PublisherEventCallbacks(use_default_callbacks=False)


def input_subscription(logger, topic: str) -> SubscriptionEventCallbacks:
    """One event handler: warn (once a second) when a publisher with incompatible QoS appears."""

    def on_incompatible_qos(event: QoSRequestedIncompatibleQoSInfo) -> None:
        logger.warning(f"a publisher on {topic} offers incompatible QoS "
                       f"({qos_policy_name_from_kind(event.last_policy_kind)}): its messages are not received",
                       throttle_duration_sec=1.0)

    return SubscriptionEventCallbacks(incompatible_qos=on_incompatible_qos, use_default_callbacks=False)


def set_timer_slack_ns(slack_ns: int) -> bool:
    """Ask Linux for a timer slack of ``slack_ns`` for the calling thread (``prctl(PR_SET_TIMERSLACK)``,
    no privilege needed). A thread's timed waits may end up to its slack late, 50 us by default for
    a normal thread; a 1 kHz loop whose tick is the deadline of a wait (the simulator's real-time
    mode) and a zero-timeout poll pay it (measured here: an rcl wait that finds nothing took 89 us
    at the default slack, 30 us at 1 us; a 1 ms wait ended 164 us late, at 1 us slack 82 us).
    Returns False where prctl is not there (not Linux)."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, int(slack_ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class HotCallbackGroup(ReentrantCallbackGroup):
    """The group of the subscriptions a :class:`HotLoop` serves: the executor never waits on those
    subscriptions (``can_execute`` is False for them), so their messages are taken by the hot loop
    only. Their QoS event handlers (incompatible QoS), which join the subscription's group, are
    still the executor's."""

    def can_execute(self, entity) -> bool:
        return not isinstance(entity, Subscription) and super().can_execute(entity)

    def beginning_execution(self, entity) -> bool:
        return not isinstance(entity, Subscription) and super().beginning_execution(entity)


class HotLoop:
    """A loop that waits on the hot subscriptions only, and serves the rest of the node through its
    executor once a period.

    rclpy's SingleThreadedExecutor builds a wait set of every entity of the node (parameter and
    lifecycle services, timers, the subscriptions) on every ``spin_once`` and dispatches through
    tasks and generators; at 1 kHz that is most of a node's CPU (measured: docs/benchmarks.md). Here
    one small rcl wait set holds only ``subscriptions()`` (the inputs of the 1 kHz path) and the
    node's /clock subscription when it runs on sim time (so that the node clock is as fresh as
    under the executor); a ready one is taken directly (``take_message``) and its callback called,
    in this thread. Every ``period_s`` of the steady clock :meth:`serve` runs ``on_period()`` (the
    node's watchdog tick), and every ``executor_period_s`` the executor's ready callbacks (a
    parameter or lifecycle service, the diagnostics timer; at most ``MAX_SERVED`` a time).
    Everything runs in this one thread, between two samples: a parameter change or a lifecycle
    transition takes effect at a sample boundary, no lock is needed and the GIL is never contended.

    When that work is done matters at 1 kHz: one poll of rclpy's executor costs 0.2-0.3 ms here
    (it builds a wait set of every entity of the node), and a sample that arrives meanwhile waits
    for it. So the period's work runs right after a wait that handed over a hot message (the
    sample just answered: the next one is a period away), and only when no message comes for
    ``grace_s`` after it is due does it run without one (inputs stopped: the watchdog tick is at
    most ``grace_s`` late). The executor is polled every ``executor_period_s`` (services answer
    within it), not every tick. :meth:`run` returns when the
    future ``stop`` is done (a signal handler sets it: the wait lasts at most ``period_s`` +
    ``grace_s``, so a signal is acted on within it); it raises ExternalShutdownException when the context is shut down.

    The hot subscriptions must be in :class:`HotCallbackGroup` (the executor would wait on them
    too otherwise); the /clock one stays in its group (taken by whichever loop comes first, each
    message once).
    """

    MAX_SERVED = 8  # executor callbacks served per poll at most (a backlog drains over polls)
    GRACE_S = 0.002  # [s] how long due work waits for a hot message to come first (2 periods at 1 kHz)
    EXECUTOR_PERIOD_S = 0.05  # [s] how often the executor is polled (services, timers)

    def __init__(self, node, executor, subscriptions, period_s: float, on_period=None,
                 grace_s: float = GRACE_S, executor_period_s: float = EXECUTOR_PERIOD_S) -> None:
        self.node, self.executor = node, executor
        self.subscriptions = subscriptions  # () -> the subscriptions to wait on, now
        self.period_ns = int(round(period_s * 1e9))
        self.grace_ns = int(round(grace_s * 1e9))
        self.executor_period_ns = int(round(executor_period_s * 1e9))
        self.on_period = on_period
        self.taken = 0  # messages taken by this loop
        self.served = 0  # executor callbacks served
        self.waits = 0  # waits on the hot wait set
        self.empty_waits = 0  # ... that handed over no message (timeouts, or a message another took)
        self.last_hot = 0  # input messages (not /clock) the last wait handed over
        self.rescued = 0  # ... taken by :meth:`rescue`: queued, but no wait had reported them
        self._wait_set = None
        self._held: tuple = ()
        self._clock_subs: list = []
        self._next_ns = time.monotonic_ns() + self.period_ns
        self._next_executor_ns = time.monotonic_ns()
        self.serve_clock()
        # the waits' timeouts are the loop's deadlines (the next tick, the period's work): 1 us of
        # timer slack instead of the default 50 us for this thread (set_timer_slack_ns)
        self.timer_slack = set_timer_slack_ns(TIMER_SLACK_NS)
        # what the node built at start (modules, the law, numba's compiled code) leaves the garbage
        # collector's generations: a full collection then walks only what the loop allocates,
        # instead of pausing the 1 kHz loop for milliseconds over every object of the process
        gc.collect()
        gc.freeze()

    def serve_clock(self) -> None:
        """Find the node's /clock subscription (use_sim_time; it comes and goes with the parameter)."""
        self._clock_subs = [s for s in self.node.subscriptions if s.topic_name == "/clock"]

    def wait_once(self, timeout_ns: int) -> int:
        """Wait at most ``timeout_ns`` for a hot message; handle every one queued. Returns how many."""
        if not self.node.context.ok():
            raise ExternalShutdownException()
        self.last_hot = 0
        subs = tuple(self.subscriptions()) + tuple(self._clock_subs)
        if subs != self._held:  # a transition created or destroyed inputs: a wait set of the new size
            self._wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, self.node.context.handle) if subs else None
            self._held = subs
        if self._wait_set is None:
            time.sleep(max(0, timeout_ns) * 1e-9)
            return 0
        wait_set = self._wait_set
        try:
            with ExitStack() as handles:  # a subscription destroyed meanwhile waits for the wait to end
                wait_set.clear_entities()
                for sub in subs:
                    handles.enter_context(sub.handle)
                    wait_set.add_subscription(sub.handle)
                wait_set.wait(max(0, timeout_ns))
                ready = [sub for i, sub in enumerate(subs) if wait_set.is_ready("subscription", i)]
        except InvalidHandle:  # destroyed between two waits: the next wait has the new set
            self._held = ()
            return 0
        self.waits += 1
        n = hot = 0
        for sub in ready:
            k = self._take_all(sub)
            n += k
            hot += k if sub.topic_name != "/clock" else 0
        self.empty_waits += n == 0
        self.last_hot = hot  # /clock alone is not a sample answered (ready_to_serve)
        return n

    def _take_all(self, sub) -> int:
        """Take and handle every message queued on ``sub`` (a stalled process finds several: each
        is a sample to answer, in order)."""
        n = 0
        while True:
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
            except InvalidHandle:  # destroyed by a callback of this loop (cleanup)
                return n
            if taken is None:
                return n
            n += 1
            self.taken += 1
            sub.callback(taken[0])

    def rescue(self) -> int:
        """Take what is queued on the hot subscriptions although no wait reported it (each period,
        before its work; an empty take costs microseconds). A wait set that misses a sample's
        wake-up would otherwise leave it in the reader for good: seen once in a lockstep run under
        load, the controller's wait never reported drive_state sample 863 and both nodes waited
        for 413 s, until a re-send of the sample (simulator_node, lockstep_timeout_s) came."""
        n = 0
        for sub in self._held:
            n += self._take_all(sub)
        self.rescued += n
        return n

    def summary(self) -> str:
        return (f"hot loop: {self.taken} messages taken from the input wait set in {self.waits} waits "
                f"({self.empty_waits} without a message, {self.rescued} taken unreported), {self.served} "
                "executor callbacks served between samples")

    def due(self) -> bool:
        return time.monotonic_ns() >= self._next_ns

    def ready_to_serve(self, now_ns: int | None = None) -> bool:
        """Whether the due work runs now (``now_ns`` of ``time.monotonic_ns()``, read if not given):
        right after a wait that handed over an input message (not /clock alone), or ``grace_s``
        after it fell due when none came."""
        now = time.monotonic_ns() if now_ns is None else now_ns
        return now >= self._next_ns and (self.last_hot > 0 or now >= self._next_ns + self.grace_ns)

    def _wait_ns(self, now_ns: int) -> int:
        """The wait's timeout: until the work falls due, or (due already) until its grace ends."""
        return self._next_ns - now_ns if now_ns < self._next_ns else self._next_ns + self.grace_ns - now_ns

    def serve(self) -> None:
        """The period's work: ``on_period()``, then (every ``executor_period_s``) the executor's
        ready callbacks."""
        now = time.monotonic_ns()
        self._next_ns = max(self._next_ns + self.period_ns, now)
        self.rescue()
        if self.on_period is not None:
            self.on_period()
        if now < self._next_executor_ns:
            return
        self._next_executor_ns = max(self._next_executor_ns + self.executor_period_ns, now)
        for _ in range(self.MAX_SERVED):
            try:
                handler, _, _ = self.executor.wait_for_ready_callbacks(timeout_sec=0)
            except (TimeoutException, ShutdownException):
                break
            handler()
            if handler.exception() is not None:
                raise handler.exception()
            self.served += 1
        self.serve_clock()

    def run(self, stop) -> None:
        """Until ``stop`` is done; raises ExternalShutdownException when the context goes down."""
        while not stop.done():
            self.wait_once(self._wait_ns(time.monotonic_ns()))
            if self.ready_to_serve() and not stop.done():
                self.serve()

    def run_until(self, deadline_ns: int) -> None:
        """Handle hot messages (and the period's work when due) until ``deadline_ns`` of
        ``time.monotonic_ns()``: the wait ends at the deadline, not at the next message after it."""
        while (left := deadline_ns - (now := time.monotonic_ns())) > 0:
            self.wait_once(min(left, max(0, self._wait_ns(now))))
            if self.ready_to_serve():
                self.serve()
