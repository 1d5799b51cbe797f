# SPDX-License-Identifier: Apache-2.0
"""security/policy.xml (SROS2) against the code. SROS2 itself cannot run here (the Fast DDS in
the wheels has no security plugins, docs/security.md): this checks what the policy says, by
reading it as sros2's policy format 0.2.0 defines it (profiles of topics/services with
ALLOW/DENY qualifiers, names relative to the profile's namespace, ``~/`` the node's own)."""

import re
import xml.etree.ElementTree as ET

from cases import REPO

from railslip_msgs_py.contract import names as N

POLICY = REPO / "security" / "policy.xml"
PARAMETER_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "list_parameters",
                      "set_parameters", "set_parameters_atomically")
LIFECYCLE_SERVICES = ("change_state", "get_state", "get_available_states", "get_available_transitions",
                      "get_transition_graph")


def _resolve(name: str, ns: str, node: str) -> str:
    base = ns.rstrip("/")
    if name.startswith("~/"):
        return f"{base}/{node}/{name[2:]}"
    return name if name.startswith("/") else f"{base}/{name}"


def rules() -> dict[tuple[str, str], dict[tuple[str, str], set[str]]]:
    """(enclave, node) -> (permission, qualifier) -> fully qualified names."""
    root = ET.parse(POLICY).getroot()
    assert root.tag == "policy" and root.get("version") == "0.2.0"
    out = {}
    for enclave in root.iter("enclave"):
        for profile in enclave.iter("profile"):
            ns, node = profile.get("ns"), profile.get("node")
            table: dict[tuple[str, str], set[str]] = {}
            for group in profile:
                assert group.tag in ("topics", "services", "actions"), group.tag
                for permission, qualifier in group.attrib.items():
                    assert qualifier in ("ALLOW", "DENY"), qualifier
                    table.setdefault((permission, qualifier), set()).update(
                        _resolve(e.text.strip(), ns, node) for e in group)
            out[(enclave.get("path"), node)] = table
    return out


def test_only_the_controller_may_publish_torque_command():
    table = rules()
    command = "/" + N.TORQUE_COMMAND
    allowed = {key for key, r in table.items() if command in r.get(("publish", "ALLOW"), set())}
    assert allowed == {("/railslip/controller", "railslip_controller")}
    for key, r in table.items():
        if key not in allowed:
            assert command in r.get(("publish", "DENY"), set()), f"{key} lacks an explicit publish DENY"


def test_only_the_controller_serves_its_services():
    table = rules()
    source = (REPO / "railslip_control" / "ros" / "controller_node.py").read_text()
    own = set(re.findall(r'create_service\(\s*\w+,\s*"~/(\w+)"', source))
    assert own, "the controller's services were not found in controller_node.py"
    services = {f"/railslip_controller/{s}" for s in (*PARAMETER_SERVICES, *LIFECYCLE_SERVICES, *own)}
    controller = table[("/railslip/controller", "railslip_controller")]
    assert services <= controller[("reply", "ALLOW")]
    for key, r in table.items():
        if key[1] != "railslip_controller":
            served = r.get(("reply", "ALLOW"), set())
            assert not {s for s in served if s.startswith("/railslip_controller/")}, key


def test_the_controller_profile_covers_its_inputs_and_outputs():
    controller = rules()[("/railslip/controller", "railslip_controller")]
    inputs = {N.WHEEL_SPEED, N.VEHICLE_VELOCITY, N.VEHICLE_ACCELERATION, N.MOTOR_CURRENT, N.DESIRED_SLIP,
              N.DRIVE_STATE}
    assert {"/" + t for t in inputs} | {N.CLOCK} <= controller[("subscribe", "ALLOW")]
    assert {"/" + N.TORQUE_COMMAND, "/" + N.CONTROLLER_STATE, N.DIAGNOSTICS} <= controller[("publish", "ALLOW")]


def test_every_profile_names_a_node_of_the_package():
    from railslip_msgs_py.gateways.can_parameters import CAN_GATEWAY_NODE
    from railslip_msgs_py.gateways.ros2_control import ADAPTER_NODE

    nodes = {"railslip_controller", "railslip_simulator", "railslip_recorder", CAN_GATEWAY_NODE, ADAPTER_NODE,
             "railslip_operator"}  # the operator's tools: run with --ros-args -r __node:=railslip_operator
    assert {node for _, node in rules()} <= nodes


def test_the_policy_reader_resolves_names_as_sros2_does():
    assert _resolve("torque_command", "/", "n") == "/torque_command"
    assert _resolve("torque_command", "/axle_1", "n") == "/axle_1/torque_command"
    assert _resolve("~/enable", "/axle_1", "railslip_controller") == "/axle_1/railslip_controller/enable"
    assert _resolve("/clock", "/axle_1", "n") == "/clock"


# each node module -> its profile: every topic constant the module uses is allowed there
NODE_MODULES = {
    ("/railslip/controller", "railslip_controller"): "railslip_control/ros/controller_node.py",
    ("/railslip/simulator", "railslip_simulator"): "railslip_sim/ros/simulator_node.py",
    ("/railslip/gateway", "railslip_can_gateway"): "railslip_msgs_py/ros/can_gateway_node.py",
    ("/railslip/gateway", "railslip_ros2_control_adapter"): "railslip_msgs_py/ros/ros2_control_adapter.py",
}
TOPIC_CONSTANTS = {name: getattr(N, name) for name in dir(N)
                   if name.isupper() and isinstance(getattr(N, name), str) and getattr(N, name) in N.TOPICS}


def _fq(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def test_every_topic_a_node_uses_is_in_its_profile():
    """A topic missing from a profile is denied under Enforce: the node runs, the messages never
    arrive (traction_demand was missing: the demand was stale for ever, the torque 0 N m)."""
    table = rules()
    for key, module in NODE_MODULES.items():
        used = set(re.findall(r"\bC\.([A-Z_]+)\b", (REPO / module).read_text())) & set(TOPIC_CONSTANTS)
        assert used, module
        allowed = table[key].get(("publish", "ALLOW"), set()) | table[key].get(("subscribe", "ALLOW"), set())
        missing = sorted(TOPIC_CONSTANTS[c] for c in used if _fq(TOPIC_CONSTANTS[c]) not in allowed)
        assert not missing, f"{module} uses {missing}, not allowed in the profile {key}"


def test_the_demand_and_the_recorder_topics_flow_where_the_nodes_send_them():
    table = rules()
    controller = table[("/railslip/controller", "railslip_controller")]
    simulator = table[("/railslip/simulator", "railslip_simulator")]
    assert _fq(N.TRACTION_DEMAND) in controller[("subscribe", "ALLOW")]
    assert {_fq(N.TRACTION_DEMAND), _fq(N.DRIVE_STATE)} <= simulator[("publish", "ALLOW")]
    from railslip_msgs_py.bag.node_parameters import DEFAULT_TOPICS

    recorder = table[("/railslip/recorder", "railslip_recorder")]
    assert {_fq(t) for t in DEFAULT_TOPICS} <= recorder[("subscribe", "ALLOW")]
