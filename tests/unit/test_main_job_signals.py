# SPDX-License-Identifier: Apache-2.0
"""The main job (closed_loop, bash .ci/main.sh) stopped by SIGTERM or Ctrl-C mid-run: it stops its
nodes (run_ros's finally: each leaves with 0 N m), says the run is incomplete and where its logs and
bag are, and exits 130. Before: SIGINT gave a KeyboardInterrupt traceback, SIGTERM "error: failed to
create timer: the given context is not valid" and exit 1. (By hand, over DDS: the three node
processes were gone and the controller's log ended with its last 0 N m.)"""

import os
import signal
import time

import pytest

from railslip_sim.ros import dds_experiment, four_axle_experiment


JOBS = {"closed_loop": (dds_experiment, "run_ros", ["--no-plots"]),
        "closed_loop_four_axle": (four_axle_experiment, "run_four_axle_ros", [])}


@pytest.mark.parametrize("job", sorted(JOBS))
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_run_stops_the_job_with_a_message_and_exit_130(tmp_path, monkeypatch, capsys, signum, job):
    """Also when the process had another handler for the signal before (a library's that does not
    raise, as rclpy's C-level one may hand SIGINT on from another thread while this thread waits):
    the job sets its own for the run and puts the previous ones back."""
    module, run_name, extra = JOBS[job]
    stopped = []

    def run(*args, **kwargs):  # stands for the run: the signal arrives while it waits on the nodes
        try:
            os.kill(os.getpid(), signum)
            time.sleep(5.0)  # the handler interrupts this at once
            raise AssertionError("the signal did not stop the run")
        finally:
            stopped.append(True)  # the run's finally stops the node processes

    def ignore(number, frame):
        pass

    monkeypatch.setattr(module, run_name, run)
    before = {s: signal.signal(s, ignore) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert module.main(["--out", str(tmp_path), *extra]) == 130
        assert stopped
        assert signal.getsignal(signal.SIGINT) is ignore and signal.getsignal(signal.SIGTERM) is ignore
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
    err = capsys.readouterr().err
    assert "interrupted" in err and "incomplete" in err and str(tmp_path) in err
