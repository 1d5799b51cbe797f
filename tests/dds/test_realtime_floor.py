# SPDX-License-Identifier: Apache-2.0
"""The real-time floor (tests/bench/realtime_floor.py) and the account of the misses
(tests/bench/realtime_trace.py), the tools the 1 kHz figures in docs/benchmarks.md come from.
Judged by counts and stamps: every sample published once on the 1 kHz grid, each answer carries
its sample's stamp and comes after it (one CLOCK_MONOTONIC for both processes), and the plant's
``realtime:`` line counts what its trace holds; the share answered is not judged (it is the
machine's, docs/benchmarks.md)."""

import os
import re
import subprocess
import sys

import numpy as np
from cases import REPO
from ros_harness import next_domain_id

SCRIPT = REPO / "tests/bench/realtime_floor.py"
sys.path.insert(0, str(REPO / "tests/bench"))


def test_the_floor_answers_each_sample_with_its_stamp_and_scores_like_the_simulator(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(REPO))
    echo = subprocess.Popen([sys.executable, str(SCRIPT), "echo", "--trace", str(tmp_path / "echo.npz")], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        out = subprocess.run([sys.executable, str(SCRIPT), "plant", "--samples", "1500", "--trace",
                              str(tmp_path / "plant.npz")], env=env, capture_output=True, text=True, timeout=90)
    finally:
        echo.send_signal(2)
        echo.wait(20)
    assert out.returncode == 0, out.stdout + out.stderr
    assert echo.returncode == 0, echo.stderr.read()
    line = re.search(r"realtime: (\d+) samples, answered in time ([\d.]+) % \((\d+) late answers\)", out.stdout)
    assert line, out.stdout
    plant, answers = np.load(tmp_path / "plant.npz"), np.load(tmp_path / "echo.npz")
    pub, recv, late = plant["pub_ns"], plant["recv_ns"], plant["late_ns"]
    assert int(line.group(1)) == pub.size == 1500
    assert np.all(np.diff(pub) > 0)  # one sample per tick, in order
    answered = recv > 0
    assert abs(float(line.group(2)) - 100.0 * answered.sum() / pub.size) < 0.006  # the line counts the trace
    assert int(line.group(3)) == np.sum(late > 0)
    # per sample index; the echo's arrays end at the last sample it took (a sample a stalled echo
    # never took, KEEP_LAST 10, is 0)
    take, answer = (np.pad(answers[key], (0, pub.size - answers[key].size)) for key in ("take_ns", "answer_ns"))
    taken = take > 0
    assert answered.sum() > 0 and np.all(taken[answered])  # an answer with a sample's stamp: the echo took it
    # causal order on the one clock (each side stamps before its publish call, and after it returns:
    # the other process may take the message before the call returns): plant's publish called <
    # echo took it < its publish returned, echo took it < the answer received (in time, or late)
    assert np.all(take[taken] > plant["send_ns"][taken]) and np.all(answer[taken] >= take[taken])
    assert np.all(recv[answered] > take[answered])
    got = late > 0
    assert not np.any(got & answered) and np.all(late[got] > take[got])


def _save(path, **arrays):
    np.savez(path, **{k: np.asarray(v, np.int64) for k, v in arrays.items()})


def test_the_account_sorts_each_miss_by_where_it_was_lost(tmp_path):
    from realtime_trace import account

    ms = 1_000_000
    t0 = 10_000 * ms
    stamps = [k * ms for k in range(6)]
    pub = [t0 + k * ms + 50_000 for k in range(6)]
    # sample 0 in time; 1 never taken; 2 taken 0.9 ms late; 3 controller took 0.6 ms; 4 answer lost on
    # the way back; 5 answered quickly but received after the next tick
    _save(tmp_path / "sim.npz", **{"published.0": stamps, "published.1": pub,
                                   "received.0": [stamps[0], stamps[2], stamps[3], stamps[5]],
                                   "received.1": [pub[0] + 300_000, pub[2] + 1_100_000, pub[3] + 900_000,
                                                  pub[5] + 1_200_000],
                                   "received.2": [1, 0, 0, 0], "advance.0": [], "advance.1": []})
    steps = [0, 2, 3, 4, 5]
    take = [pub[k] + (900_000 if k == 2 else 100_000) for k in steps]
    end = [t + (600_000 if k == 3 else 50_000) for k, t in zip(steps, take)]
    _save(tmp_path / "ctl.npz", **{"step.0": [stamps[k] for k in steps], "step.1": take, "step.2": end,
                                   "serve.0": [pub[4] + 200_000], "serve.1": [pub[4] + 500_000], "serve.2": [1],
                                   "serve.3": [1], "diag.0": [], "diag.1": [], "tick.0": [], "tick.1": [],
                                   "gc_start.0": [pub[3] + 100_000], "gc_start.1": [0]})
    text = account(str(tmp_path / "sim.npz"), str(tmp_path / "ctl.npz"))
    head = text.splitlines()[0]
    assert head.startswith("5 of 6 samples missed (16.67 % answered)")
    for kind in ("never taken by the controller 1", "taken late (hop to the controller > 0.8 ms) 1",
                 "controller slow (take -> answer > 0.5 ms) 1", "answer late on the way back 1",
                 "answer taken after the next tick 1"):
        assert kind in head
    assert "executor poll 2 of 5" in text  # the poll after sample 4's publish: within +-1 ms of samples 4 and 5
    assert "GC 2 of 5" in text  # the collection after sample 3's publish: within +-1 ms of samples 3 and 4
