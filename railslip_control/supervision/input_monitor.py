# SPDX-License-Identifier: Apache-2.0
"""Bookkeeping of the controller's input streams, free of ROS: which sample is the latest, which
samples were rejected and why, when a set of inputs is complete enough to act on, and which
inputs are stale. docs/fail_safe.md states these rules for gateway authors.

A sample is rejected, counted by reason and never used when (checked in this order):
- ``non_finite``: a value is NaN or infinite;
- ``implausible``: a value is beyond its plausibility limit (``plausibility.*``);
- ``future``: it is stamped more than ``future_tolerance_ns`` ahead of the node's clock;
- ``too_old``: it is stamped more than ``max_age_ns`` behind the node's clock;
- ``repeated``: its stamp equals the last accepted one of the same stream (a second delivery of
  that very sample, same values, is counted but leaves the stream trusted; other values under the
  same stamp make it untrusted until its next accepted sample, as every other reason does);
- ``out_of_order``: its stamp is before the last accepted one of the same stream.
The node's clock is ROS time (sim time under use_sim_time); without one (the offline re-run, a
sim clock that has not started) the two clock rules are skipped.

A stream whose time base jumps back (a gateway restart, a simulator restarted at t = 0) would be
out of order for ever: after ``resync_samples`` consecutive out-of-order samples that increase
among themselves, the newest becomes the stream's latest sample (a new time base, counted as a
``time_base_resync`` event). A single stray stamp never silences a stream: a future one is
rejected, a past one is out of order and does not move the stream's clock.

The wheel-speed stream is the sampling clock. A wheel-speed sample is acted on as soon as every
required input has a sample stamped no earlier than ``sync_tolerance_ns`` before it (in lockstep
all stamps are equal, so this is exact and deterministic); otherwise when the next wheel-speed
sample arrives, with the freshest values there are.

An optional input (``optional``: desired_slip when it is not required) is waited for in the same
way while it is *expected*, i.e. while its stream follows the sampling clock: its newest sample is
stamped no earlier than the last step's trigger (less the sync tolerance), or, before its first
sample, while the node knows a publisher of it (``announced``). So a desired_slip published with
every sample is used at the trigger's own stamp in every step (lockstep: deterministic; before
this rule the previous sample was used in 21-29 % of the steps), while one published at a lower
rate or with other stamps is not waited for and the step takes the freshest value there is. A
stream that is expected and does not come holds a step back until the next wheel-speed sample at
most (in lockstep, where none comes before the answer, like a missing required input). An input
the law does not take but a stage fuses (``awaited``: vehicle_acceleration for a Kalman stage with
``estimator.accel_noise_m_s2`` > 0) is waited for by the same rule, so that a step fuses the
reading of its own stamp whichever topic arrives first; a rejected or stale one never holds a step
(the stage then runs without it). An input is stale for a wheel-speed sample
when it has no sample, or its newest sample is more than ``stale_after_ns`` older than the
wheel-speed stamp, or more than ``future_tolerance_ns`` ahead of it.
"""

from __future__ import annotations

import math
from collections import defaultdict

NON_FINITE = "non_finite"
IMPLAUSIBLE = "implausible"
FUTURE = "future"
TOO_OLD = "too_old"
REPEATED = "repeated"
OUT_OF_ORDER = "out_of_order"
CONTRACT = "contract"
REJECT_REASONS = (NON_FINITE, IMPLAUSIBLE, FUTURE, TOO_OLD, REPEATED, OUT_OF_ORDER, CONTRACT)
VALUE_REASONS = (NON_FINITE, IMPLAUSIBLE, CONTRACT)  # the stamp may still be good
TIME_BASE_RESYNC = "time_base_resync"


class InputMonitor:
    def __init__(self, required: tuple[str, ...], stale_after_ns: int, sync_tolerance_ns: int,
                 future_tolerance_ns: int = 50_000_000, max_age_ns: int = 1_000_000_000, resync_samples: int = 10,
                 limits: dict[str, tuple[float, float]] | None = None) -> None:
        self.required = tuple(required)
        self.stale_after_ns = int(stale_after_ns)
        self.sync_tolerance_ns = int(sync_tolerance_ns)
        self.future_tolerance_ns = int(future_tolerance_ns)
        self.max_age_ns = int(max_age_ns)
        self.resync_samples = int(resync_samples)
        self.limits = dict(limits or {})  # topic -> (|value| max, |extra| max)
        self.latest: dict[str, object] = {}
        self.accepted: dict[str, int] = defaultdict(int)
        self.rejected: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self.events: dict[str, int] = defaultdict(int)
        self.bad: set[str] = set()  # streams whose most recent sample was rejected
        self._chain: dict[str, tuple[int, int]] = {}  # topic -> (stamp, count) of a new time base
        self.optional: tuple[str, ...] = ()  # waited for while expected (see the module docstring)
        self.awaited: tuple[str, ...] = ()  # waited for while expected, never holding a step (the docstring)
        self.announced: set[str] = set()  # optional and awaited inputs the node knows a publisher of
        self.last_step_ns: int | None = None  # the trigger stamp of the last step taken

    def reject(self, topic: str, reason: str) -> str:
        self.rejected[topic][reason] += 1
        self.bad.add(topic)
        return reason

    def check_value(self, topic: str, sample) -> str | None:
        if not (math.isfinite(sample.value) and math.isfinite(sample.extra)):
            return NON_FINITE
        lim = self.limits.get(topic)
        if lim is not None and (abs(sample.value) > lim[0] or abs(sample.extra) > lim[1]):
            return IMPLAUSIBLE
        return None

    def check_stamp(self, topic: str, stamp_ns: int, now_ns: int | None) -> str | None:
        if now_ns is not None:
            if stamp_ns - now_ns > self.future_tolerance_ns:
                return FUTURE
            if now_ns - stamp_ns > self.max_age_ns:
                return TOO_OLD
        previous = self.latest.get(topic)
        if previous is not None:
            if stamp_ns == previous.stamp_ns:
                return REPEATED
            if stamp_ns < previous.stamp_ns:
                return OUT_OF_ORDER
        return None

    def offer(self, topic: str, sample, now_ns: int | None = None) -> str | None:
        """Accept ``sample`` (with ``stamp_ns``, ``value``, ``extra``) or return why not."""
        reason = self.check_value(topic, sample) or self.check_stamp(topic, sample.stamp_ns, now_ns)
        if reason == OUT_OF_ORDER and self._continues_chain(topic, sample.stamp_ns):
            self.events[f"{TIME_BASE_RESYNC}.{topic}"] += 1
            reason = None
        if reason is not None:
            previous = self.latest.get(topic)
            if reason == REPEATED and (sample.value, sample.extra) == (previous.value, previous.extra):
                # a second delivery of the accepted sample (a frame seen twice, a sample re-sent): not
                # used again, counted, but the accepted one stays trusted (the step is not held for it)
                self.rejected[topic][reason] += 1
                return reason
            return self.reject(topic, reason)
        self._chain.pop(topic, None)
        self.latest[topic] = sample
        self.accepted[topic] += 1
        self.bad.discard(topic)
        return None

    def _continues_chain(self, topic: str, stamp_ns: int) -> bool:
        """Count consecutive increasing out-of-order samples; True when they make a new time base."""
        chain = self._chain.get(topic)
        count = chain[1] + 1 if chain is not None and stamp_ns > chain[0] else 1
        self._chain[topic] = (stamp_ns, count)
        return count >= self.resync_samples

    def chain_length(self, topic: str) -> int:
        """How many consecutive increasing out-of-order samples of ``topic`` (a new time base on
        its way) there are; 0 when none."""
        chain = self._chain.get(topic)
        return chain[1] if chain is not None else 0

    def expected(self, topic: str) -> bool:
        """An optional input follows the sampling clock (see the module docstring)."""
        sample = self.latest.get(topic)
        if sample is None:
            return topic in self.announced
        return self.last_step_ns is None or sample.stamp_ns >= self.last_step_ns - self.sync_tolerance_ns

    def ready(self, trigger_ns: int) -> bool:
        """Every required input, and every optional or awaited input that is expected, has a sample no
        earlier than trigger - sync tolerance."""
        limit = trigger_ns - self.sync_tolerance_ns
        return (all((s := self.latest.get(t)) is not None and s.stamp_ns >= limit for t in self.required)
                and all((s := self.latest.get(t)) is not None and s.stamp_ns >= limit
                        for t in self.optional if self.expected(t))
                and all((s := self.latest.get(t)) is not None and s.stamp_ns >= limit
                        for t in self.awaited if t not in self.bad and self.expected(t)))

    def stale(self, trigger_ns: int) -> list[str]:
        """Required inputs missing, older than stale_after or ahead of the trigger by more than the
        future tolerance, with ages; and inputs whose newest sample was rejected."""
        out = []
        for topic in self.required:
            sample = self.latest.get(topic)
            if sample is None:
                out.append(f"{topic}: no sample yet")
            elif trigger_ns - sample.stamp_ns > self.stale_after_ns:
                out.append(f"{topic}: {(trigger_ns - sample.stamp_ns) / 1e6:.1f} ms old")
            elif sample.stamp_ns - trigger_ns > self.future_tolerance_ns:
                out.append(f"{topic}: {(sample.stamp_ns - trigger_ns) / 1e6:.1f} ms ahead of wheel_speed")
        return out

    def rejected_inputs(self) -> list[str]:
        """Required inputs whose most recent sample was rejected (they are not trusted until the next
        accepted one)."""
        return [t for t in self.required if t in self.bad]

    def total_rejected(self) -> int:
        return sum(sum(r.values()) for r in self.rejected.values())
