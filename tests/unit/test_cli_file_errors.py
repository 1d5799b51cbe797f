# SPDX-License-Identifier: Apache-2.0
"""The offline tools with an --out they cannot write, and suite with a wrong argument: one line
naming the path and the reason, exit 2. Before: experiment, fit_adhesion, evaluate, sweep, suite,
closed_loop and closed_loop_four_axle died in pathlib's traceback (FileNotFoundError,
NotADirectoryError); suite did so only after all its 484 runs, and `suite --laws nosuch` or
`--jobs 0` ended in a ValueError traceback from its process pool."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

from railslip_sim import cli
from railslip_sim.evaluation import suite, sweep
from railslip_sim.scenarios import experiment
from railslip_sim.tools import fit_adhesion

REPO = Path(__file__).resolve().parents[2]


def _last_error(capsys) -> str:
    lines = [line for line in capsys.readouterr().err.replace("\r", "\n").splitlines() if line.strip()]
    assert lines and "Traceback" not in "\n".join(lines), lines
    return lines[-1]


@pytest.fixture()
def blocked(tmp_path) -> Path:
    """A path below a plain file: no folder can be made there (as root too)."""
    afile = tmp_path / "a_file"
    afile.write_text("")
    return afile / "out"


def test_experiment_with_an_out_below_a_file(blocked, capsys):
    assert experiment.main(["--out", str(blocked), "--no-plots"]) == 2
    line = _last_error(capsys)
    assert line.startswith(f"error: {blocked}") and line.endswith("Not a directory"), line


def test_fit_adhesion_with_an_out_below_a_file(blocked, capsys):
    assert fit_adhesion.main(["--curve", "0.4", "0.12", "2", "--max-epochs", "3", "--out", str(blocked / "t.yaml")]) == 2
    assert _last_error(capsys) == f"error: {blocked}: Not a directory"


def test_a_folder_over_a_file_is_named_as_such(tmp_path, capsys):
    (tmp_path / "x").write_text("")
    assert fit_adhesion.main(["--curve", "0.4", "0.12", "2", "--max-epochs", "3", "--out", str(tmp_path / "x" / "t.yaml")]) == 2
    assert _last_error(capsys) in (f"error: {tmp_path / 'x'}: is a file, not a folder",
                                   f"error: {tmp_path / 'x'}: Not a directory")


def test_sweep_with_an_out_below_a_file(blocked, capsys):
    assert sweep.main([str(REPO / "config/sweeps/ep07_gain_and_adhesion.yaml"), "--out", str(blocked)]) == 2
    assert _last_error(capsys) == f"error: {blocked}: Not a directory"


def test_suite_refuses_before_it_runs(blocked, capsys):
    ran = []
    original = suite.run_suite
    suite.run_suite = lambda *a, **k: ran.append(1) or original(*a, **k)
    try:
        assert suite.main(["--out", str(blocked), "--no-noise", "--laws", "theorem1"]) == 2
        assert _last_error(capsys) == f"error: {blocked}: Not a directory"
        assert suite.main(["--laws", "theorem1", "nosuch", "--no-noise", "--out", str(blocked.parent.parent / "s")]) == 2
        line = _last_error(capsys)
        assert line.startswith("error: no law 'nosuch' in the suite") and "theorem3" in line, line
        with pytest.raises(SystemExit) as stop:
            suite.main(["--jobs", "0"])
        assert stop.value.code == 2 and "--jobs must be >= 1, got 0" in capsys.readouterr().err
    finally:
        suite.run_suite = original
    assert not ran


def test_the_wrapper_turns_an_os_error_into_one_line(capsys):
    @cli.file_errors_as_one_line
    def main(argv=None):
        raise PermissionError(13, "Permission denied", "/data/run42_eval")

    assert main([]) == 2
    assert capsys.readouterr().err == "error: /data/run42_eval: Permission denied\n"


def test_every_offline_console_script_is_wrapped():
    """The console scripts that write run folders or files (setup.py) go through the wrapper."""
    setup = (REPO / "setup.py").read_text()
    for name in ("offline_experiment", "closed_loop", "closed_loop_four_axle", "evaluate", "fit_adhesion", "suite", "sweep"):
        module, func = re.search(rf'"{name} = ([\w.]+):(\w+)"', setup).groups()
        main = getattr(importlib.import_module(module), func)
        assert getattr(main, "__wrapped__", None) is not None, f"{name} ({module}:{func}) is not wrapped"
