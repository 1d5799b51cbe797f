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

from railslip_sim.ros import dds_experiment


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_run_stops_the_job_with_a_message_and_exit_130(tmp_path, monkeypatch, capsys, signum):
    stopped = []

    def run_ros(*args, **kwargs):  # stands for the run: the signal arrives while it waits on the nodes
        try:
            os.kill(os.getpid(), signum)
            time.sleep(5.0)  # the handler interrupts this at once
            raise AssertionError("the signal did not stop the run")
        finally:
            stopped.append(True)  # run_ros's finally stops the node processes

    monkeypatch.setattr(dds_experiment, "run_ros", run_ros)
    before = signal.getsignal(signal.SIGTERM)
    assert dds_experiment.main(["--out", str(tmp_path), "--no-plots"]) == 130
    assert stopped and signal.getsignal(signal.SIGTERM) == before
    err = capsys.readouterr().err
    assert "interrupted" in err and "incomplete" in err and str(tmp_path) in err
