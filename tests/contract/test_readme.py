# SPDX-License-Identifier: Apache-2.0
"""The README and docs/ stay true to the code.

- README.md is a front door (<= 12 KB) and every page in docs/ is reachable from it;
- the parameter tables in docs/parameters.md (controller, simulator, recorder, player) are the
  ones their declarations generate;
- every command in the README is accounted for: those that run here are run by
  tests/dds/test_readme_commands.py; those that need a full ROS install (``ros2 run``,
  ``ros2 launch``, ``ros2 service``, ``ros2 param``) name executables, launch files, config files,
  services and parameters that exist;
- every repository path a doc names exists (a stale file tree fails here);
- a controller started by hand beside the simulator follows its sim clock (``use_sim_time:=true``).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from cases import REPO

from railslip_control.runtime.parameters import CONTROLLER_PARAMETERS
from railslip_sim.tools.parameter_docs import TABLES as PARAMETER_TABLES
from railslip_sim.tools.parameter_docs import tables as parameter_tables

README = REPO / "README.md"
DOCS = REPO / "docs"
README_MAX_BYTES = 12 * 1024

# Commands of the README that run on this machine: tests/dds/test_readme_commands.py runs each.
RUN_HERE = ("bash .ci/main.sh", "bash .ci/test.sh", ".venv/bin/python -m ")
# Setting up a ROS workspace: what they do is the packaging tier's colcon build
# (tests/packaging/test_packaging.py); nothing here can run rosdep or source /opt/ros.
WORKSPACE = ("mkdir", "cd", "source", "rosdep", "colcon", "git", "pip")
INSTALLED_SHARE = "install/railslip/share/railslip/"


def readme_text() -> str:
    return README.read_text()


def command_lines(text: str) -> list[str]:
    """Every command in the ```bash blocks of a Markdown text, one per line (continuations joined,
    comments dropped), split at ``&&``."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = line.split(" #", 1)[0].strip()
            if line and not line.startswith("#"):
                commands += [part.strip() for part in line.split("&&")]
    return commands


def inline_commands(text: str) -> list[str]:
    """``ros2 ...`` commands written inline in backticks (the integration steps)."""
    return [c for c in re.findall(r"`(ros2 [^`]+)`", text)]


def console_scripts() -> set[str]:
    return set(re.findall(r'"(\w+) = railslip', (REPO / "setup.py").read_text()))


def _repo_file(token: str) -> Path:
    return REPO / token.removeprefix(INSTALLED_SHARE)


def check_ros2_command(command: str) -> None:
    """What a full ROS install would need for ``command``: raises AssertionError naming what is missing."""
    words = shlex.split(command)
    assert words[0] == "ros2", command
    verb = words[1]
    if verb == "run":
        assert words[2] == "railslip", command
        assert words[3] in console_scripts(), f"{command}: no console script {words[3]!r} in setup.py"
        for token in words[4:]:
            if token.startswith(("config/", "launch/", INSTALLED_SHARE)):
                assert _repo_file(token).is_file(), f"{command}: {token} does not ship"
    elif verb == "launch":
        assert words[2] == "railslip", command
        launch_file = REPO / "launch" / words[3]
        assert launch_file.is_file(), f"{command}: launch/{words[3]} does not exist"
        assert '"launch"' in (REPO / "setup.py").read_text(), "setup.py does not install launch/"
        for argument in (w.split(":=", 1)[0] for w in words[4:] if ":=" in w):
            assert re.search(rf'DeclareLaunchArgument\(\s*"{argument}"', launch_file.read_text()), \
                f"{command}: launch/{words[3]} declares no argument {argument!r}"
    elif verb == "service":
        assert words[2] == "call", command
        service = words[3].rsplit("/", 1)[-1]
        node = (REPO / "railslip_control" / "ros" / "controller_node.py").read_text()
        assert f'"~/{service}"' in node, f"{command}: the controller has no service ~/{service}"
        assert words[3].rsplit("/", 2)[-2] == "railslip_controller", f"{command}: the node is railslip_controller"
    elif verb == "param":
        assert words[2] == "set" and words[3].endswith("/railslip_controller"), command
        assert words[4] in {p.name for p in CONTROLLER_PARAMETERS}, f"{command}: no parameter {words[4]}"
    else:
        raise AssertionError(f"README command {command!r}: this test does not know how to check it")


def test_readme_is_a_front_door():
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes, more than {README_MAX_BYTES}: move detail to docs/"


def test_every_doc_is_reachable_from_the_readme_and_every_link_resolves():
    text = readme_text()
    linked = set(re.findall(r"\]\((docs/[^)#]+)\)", text))
    for page in sorted(DOCS.glob("*.md")):
        assert f"docs/{page.name}" in linked, f"docs/{page.name} is not linked from README.md"
    for link in linked:
        assert (REPO / link).is_file(), f"README.md links {link}, which does not exist"
    for page in DOCS.glob("*.md"):
        for link in re.findall(r"\]\(([^)#:]+\.md)\)", page.read_text()):
            assert (page.parent / link).is_file(), f"docs/{page.name} links {link}, which does not exist"


@pytest.mark.parametrize("node", [node for node, _, _ in PARAMETER_TABLES])
def test_parameter_tables_match_the_declarations(node):
    """docs/parameters.md holds, under each node's heading, every row its one table generates."""
    doc = (DOCS / "parameters.md").read_text()
    assert f"## {node}\n" in doc, f"docs/parameters.md has no section for {node}"
    section = doc.split(f"## {node}\n", 1)[1].split("\n## ", 1)[0]
    for row in parameter_tables()[node].splitlines()[2:]:
        assert row in section, (f"docs/parameters.md, {node}, is stale (regenerate: python -m "
                                f"railslip_sim.tools.parameter_docs): {row}")


def test_the_readme_lists_every_executable():
    text = readme_text()
    listed = set(re.findall(r"`(\w+)`", text.split("Executables:", 1)[1].split("\n\n", 1)[0]))
    assert console_scripts() <= listed, f"README's executables lack {sorted(console_scripts() - listed)}"


def test_readme_commands_and_ci_entry_point():
    commands = command_lines(readme_text())
    assert "bash .ci/main.sh" in commands and "bash .ci/test.sh" in commands
    assert "exec bash .ci/test.sh" in (REPO / ".ci" / "run").read_text()


def test_every_readme_command_is_run_here_or_checked_for_what_it_names():
    commands = command_lines(readme_text()) + inline_commands(readme_text())
    assert commands
    for command in commands:
        if command.startswith(RUN_HERE):
            continue  # tests/dds/test_readme_commands.py runs it
        if command.split()[0] in WORKSPACE:
            continue
        check_ros2_command(command)


@pytest.mark.parametrize("command, missing", [
    ("ros2 run railslip no_such_exe", "no console script"),
    ("ros2 run railslip controller --ros-args --params-file install/railslip/share/railslip/config/nope.yaml",
     "does not ship"),
    ("ros2 launch railslip nope.launch.py", "does not exist"),
    ("ros2 launch railslip controller.launch.py nope:=1", "declares no argument"),
    ("ros2 param set /railslip_controller gains.nope 1.0", "no parameter"),
    ("ros2 service call /railslip_controller/disable std_srvs/srv/SetBool '{data: true}'", "no service"),
    ("ros2 topic echo /x", "does not know"),
])
def test_the_command_check_catches_what_does_not_exist(command, missing):
    with pytest.raises(AssertionError, match=missing):
        check_ros2_command(command)


def check_sim_time_pairing(text: str) -> None:
    """A ``ros2 run railslip controller`` written in the same ```bash block as ``ros2 run railslip
    simulator`` runs against it: the simulator stamps with sim time from t = 0, so that controller
    needs ``use_sim_time:=true`` (under wall time it rejects every sample as too_old)."""
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        commands = command_lines(f"```bash\n{block}```")
        if not any(c.startswith("ros2 run railslip simulator") for c in commands):
            continue
        for command in commands:
            if command.startswith("ros2 run railslip controller"):
                assert "use_sim_time:=true" in shlex.split(command), \
                    f"{command!r} runs against the simulator (sim-time stamps) without -p use_sim_time:=true"


@pytest.mark.parametrize("page", ["README.md"] + sorted(f"docs/{p.name}" for p in DOCS.glob("*.md")))
def test_a_controller_started_beside_the_simulator_follows_its_clock(page):
    check_sim_time_pairing((REPO / page).read_text())


def test_the_sim_time_check_catches_a_controller_on_wall_time():
    block = ("```bash\nros2 run railslip controller --ros-args --params-file config/ep07_theorem3.yaml\n"
             "ros2 run railslip simulator --ros-args --params-file config/ep07_sec3.yaml\n```\n")
    with pytest.raises(AssertionError, match="use_sim_time"):
        check_sim_time_pairing(block)
    check_sim_time_pairing(block.replace(".yaml\nros2 run railslip sim", ".yaml -p use_sim_time:=true\nros2 run railslip sim"))


REPO_PATH = re.compile(r"`((?:railslip_control|railslip_sim|railslip_msgs_py|config|tests|launch|docs|\.ci)/[^`\s]*)`")


@pytest.mark.parametrize("page", ["README.md"] + sorted(f"docs/{p.name}" for p in DOCS.glob("*.md")))
def test_every_path_a_doc_names_exists(page):
    for path in REPO_PATH.findall((REPO / page).read_text()):
        if any(c in path for c in "<>*{}"):
            continue  # a pattern (config/ep07_<law>.yaml), not a file
        path, _, test = path.partition("::")
        assert (REPO / path.rstrip("/")).exists(), f"{page} names {path}, which does not exist"
        if test:
            assert f"def {test}(" in (REPO / path).read_text(), f"{page} names {path}::{test}, which does not exist"


def test_the_layout_map_names_every_module_and_config_folder():
    """docs/layout.md's rooms name every module of the three packages (in its room's row), every
    config/ subfolder and every launch file: a newcomer finds a file from the map."""
    text = (DOCS / "layout.md").read_text()
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `([^`]+)`[^|]*\|.*$", text, re.M)}
    missing = []
    for package in ("railslip_control", "railslip_sim", "railslip_msgs_py"):
        for module in sorted((REPO / package).rglob("*.py")):
            if module.name == "__init__.py":
                continue
            room = module.parent.relative_to(REPO).as_posix() + "/"
            row = rows.get(room, "")
            if f"`{module.name}`" not in row and f"`{module.relative_to(REPO).as_posix()}`" not in text:
                missing.append(module.relative_to(REPO).as_posix())
    for folder in sorted(p for p in (REPO / "config").iterdir() if p.is_dir()):
        if f"config/{folder.name}/" not in text:
            missing.append(f"config/{folder.name}/")
    for launch in sorted((REPO / "launch").glob("*.launch.py")):
        if launch.name not in text:
            missing.append(f"launch/{launch.name}")
    assert not missing, f"docs/layout.md does not name {missing}"
