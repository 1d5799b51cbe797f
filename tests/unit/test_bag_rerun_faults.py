# SPDX-License-Identifier: Apache-2.0
"""A re-run of a faulty recording: a wheel_speed that breaks the contract (a wrong joint name, empty
arrays) is rejected as the node rejects it and answered with a ramp step, the re-run goes on (before,
one such message aborted the whole re-run, so a faulty run could not be replayed); a topic of the
wrong type is a clear error naming it and both types (before: an AttributeError traceback); a
truncated bag is re-run as far as it goes, with a warning (before: silently)."""

import dataclasses
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from railslip_control.runtime.parameters import current_map, load_params_file, make_estimator, make_law  # noqa: E402
from railslip_msgs_py.bag.mcap_bag import BagError, BagReader, BagWriter  # noqa: E402
from railslip_msgs_py.contract import messages as C  # noqa: E402
from railslip_sim.ros import bag_rerun  # noqa: E402
from railslip_sim.scenarios.loader import load_scenario  # noqa: E402
from railslip_sim.scenarios.runner import run_closed_loop  # noqa: E402

CONFIG = Path(__file__).resolve().parents[2] / "config"
BAD = range(200, 260)  # wheel_speed samples 200..259 broken


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    traces = run_closed_loop(cfg.make_plant(), make_law(values), dataclasses.replace(cfg.scenario, duration_s=0.4),
                             estimator=make_estimator(values))
    return bag_rerun.write_run_bag(traces, tmp_path_factory.mktemp("rec") / "bag", current_map(values)), values


def rewrite(src, dst, change):
    """A copy of bag ``src`` with change(topic, index of the message on its topic, type, data) ->
    (type, data)."""
    writer, seen = BagWriter(dst), {}
    for msg in BagReader(src):
        i = seen.get(msg.topic, -1) + 1
        typ, data = change(msg.topic, i, msg.type, msg.data)
        if i == 0:
            writer.add_topic(msg.topic, typ, [])
        seen[msg.topic] = i
        writer.write(msg.topic, msg.log_time_ns, data, msg.log_time_ns)
    writer.close()
    return dst


def test_a_wheel_speed_that_breaks_the_contract_is_rejected_and_answered_with_a_ramp(recorded, tmp_path, capsys):
    bag, values = recorded

    def wrong_joint(topic, i, typ, data):
        if topic == "/wheel_speed" and i in BAD:
            msg = deserialize_message(data, JointState)
            msg.name = ["axle_9"] if i % 2 else []
            msg.velocity = list(msg.velocity) if i % 2 else []
            data = serialize_message(msg)
        return typ, data

    faulty = rewrite(bag, tmp_path / "faulty", wrong_joint)
    good = bag_rerun.rerun(bag, values)
    result = bag_rerun.rerun(faulty, values, tmp_path / "out")
    assert result["contract_errors"] == {"wheel_speed": len(BAD)}
    assert len(result["commands"]) == len(good["commands"])  # every sample answered, the bad ones too
    stamps = sorted(result["commands"])
    bad = [result["commands"][stamps[i]] for i in BAD]
    before = good["commands"][stamps[BAD[0] - 1]]
    ramp = values["limits.torque_ramp_nm_s"] * values["control_period_s"]
    assert abs(bad[0] - before) <= ramp + 1e-6 and abs(bad[0]) < abs(before)
    assert all(abs(b) <= abs(a) for a, b in zip(bad, bad[1:]))  # towards 0, never held
    assert abs(bad[-1]) <= abs(before) - (len(BAD) - 1) * ramp + 1e-6 or bad[-1] == 0.0
    states = [C.named_vector_from_msg(bag_rerun.decoder()(m)) for m in BagReader(tmp_path / "out")
              if m.topic == "/controller_state"]
    assert {int(s["status_code"]) for s in states[BAD[0]:BAD[-1] + 1]} == {C.STATUS_CODES["invalid_input"]}
    assert bag_rerun.rerun_main([str(faulty), "--controller", str(CONFIG / "ep07_theorem3.yaml")]) == 0
    err = capsys.readouterr().err
    assert f"{len(BAD)} wheel_speed messages break the contract" in err and "axle_1" in err


def test_a_topic_of_the_wrong_type_is_a_clear_error(recorded, tmp_path, capsys):
    bag, values = recorded

    def float_velocity(topic, i, typ, data):
        if topic == "/vehicle_velocity":
            return "std_msgs/msg/Float64", serialize_message(Float64(data=10.0))
        return typ, data

    faulty = rewrite(bag, tmp_path / "faulty", float_velocity)
    with pytest.raises(BagError, match="vehicle_velocity is std_msgs/msg/Float64.*geometry_msgs/msg/TwistStamped"):
        bag_rerun.rerun(faulty, values)
    assert bag_rerun.rerun_main([str(faulty), "--controller", str(CONFIG / "ep07_theorem3.yaml")]) == 2
    assert "std_msgs/msg/Float64" in capsys.readouterr().err


def test_a_truncated_bag_is_re_run_as_far_as_it_goes_with_a_warning(recorded, tmp_path, capsys):
    bag, _ = recorded
    cut = tmp_path / "cut"
    cut.mkdir()
    data = next(Path(bag).glob("*.mcap")).read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    assert bag_rerun.rerun_main([str(cut), "--controller", str(CONFIG / "ep07_theorem3.yaml")]) == 0
    out = capsys.readouterr()
    assert "truncated" in out.err and "steps re-run" in out.out


@pytest.mark.parametrize("topic", ["/torque_command", "/ground_truth"])
def test_evaluate_names_a_topic_of_the_wrong_type(recorded, tmp_path, topic):
    """evaluate, both decoders: a topic it reads with another type than the contract's is a BagError
    naming both types. Before: ground_truth as Float64 was a KeyError traceback, torque_command as
    Float64 was silently left out (the run evaluated without its commands)."""
    from railslip_sim.evaluation import bag_evaluation as E

    bag, _ = recorded
    faulty = rewrite(bag, tmp_path / "faulty", lambda t, i, typ, data: (
        ("std_msgs/msg/Float64", serialize_message(Float64(data=1.0))) if t == topic else (typ, data)))
    for traces in (E.traces_in_bulk, E.traces_per_message):
        with pytest.raises(BagError, match=f"{topic[1:]} is std_msgs/msg/Float64.*sensor_msgs/msg/JointState"):
            traces(faulty)
    assert E.evaluate_main([str(faulty)]) == 2


def test_evaluate_leaves_out_wheel_speeds_that_break_the_contract_with_a_warning(recorded, tmp_path, capsys):
    """A bag without ground_truth (the slip from the measured wheel_speed and vehicle_velocity) in
    which some wheel_speed messages lack the axle's joint: those samples are left out and counted in
    a warning, the rest is evaluated (before: one such message failed the whole bag)."""
    from railslip_sim.evaluation import bag_evaluation as E

    bag, _ = recorded
    measured = rewrite(bag, tmp_path / "measured", lambda t, i, typ, data: (typ, data))
    writer, seen = BagWriter(tmp_path / "faulty"), set()
    for msg in BagReader(measured):
        if msg.topic == "/ground_truth":
            continue
        if msg.topic not in seen:
            seen.add(msg.topic)
            writer.add_topic(msg.topic, msg.type, [])
        data = msg.data
        if msg.topic == "/wheel_speed":
            js = deserialize_message(data, JointState)
            if C.stamp_ns(js) // 1_000_000 in BAD:
                js.name, js.velocity = [], []
                data = serialize_message(js)
        writer.write(msg.topic, msg.log_time_ns, data, msg.log_time_ns)
    writer.close()
    traces, contents = E.traces_from_bag(tmp_path / "faulty")
    assert contents.left_out == {"wheel_speed": len(BAD)}
    good, _ = E.traces_from_bag(measured)
    assert traces["t_s"].size == good["t_s"].size - len(BAD)
    E.evaluate_main([str(tmp_path / "faulty")])  # 0.4 s: too short for the metrics' 0.5 s transient (exit 2)
    assert f"{len(BAD)} wheel_speed messages break the contract" in capsys.readouterr().err


def test_a_bag_of_two_namespaces_is_a_clear_error_for_evaluation_and_re_run(recorded, tmp_path):
    """A bag with the same run under /b1 and /b2 (two controllers recorded together): topics are matched by
    their last name segment, so evaluate (in bulk and message by message, and as a fleet row) and rerun refuse
    it naming both topics. Before, evaluation mixed the two: message by message the last wheel speed and the
    first command of each stamp, in bulk one channel of each topic, and the two decoders disagreed."""
    from railslip_sim.evaluation import bag_evaluation as E
    from railslip_sim.evaluation.fleet import evaluate_one

    bag, values = recorded
    writer, seen = BagWriter(tmp_path / "two"), set()
    for msg in BagReader(bag):
        for ns in ("/b1", "/b2"):
            if (ns, msg.topic) not in seen:
                writer.add_topic(ns + msg.topic, msg.type, [])
                seen.add((ns, msg.topic))
            writer.write(ns + msg.topic, msg.log_time_ns, msg.data, msg.log_time_ns)
    writer.close()
    two = tmp_path / "two"
    for traces in (E.traces_in_bulk, E.traces_per_message, E.traces_from_bag):
        with pytest.raises(BagError, match=r"/b1/\w+ and /b2/\w+ are both"):
            traces(two)
    row = evaluate_one(str(two))
    assert row["status"] == "failed" and "/b1/" in row["reason"] and "/b2/" in row["reason"]
    with pytest.raises(BagError, match=r"/b1/\w+ and /b2/\w+ are both"):
        bag_rerun.rerun(two, values)
    assert E.traces_from_bag(bag)[0]["t_s"].size == 400  # one namespace: evaluated as before


def test_a_fleet_row_decoded_message_by_message_is_the_axle_asked_for(tmp_path):
    """A fleet row (evaluate BAGS --axle axle_2) of a bag the bulk decoder does not take (here one
    torque_command with a frame id: another layout), so decoded message by message: the commands of the
    axle asked for, as ``evaluate`` of that bag alone gives them. Before, the fleet's message-by-message
    path was not given the axle: it evaluated axle_1's commands (here a constant 1 kN m, a torque total
    variation of 0 instead of the run's)."""
    from railslip_sim.evaluation import bag_evaluation as E
    from railslip_sim.evaluation.bulk_decode import LayoutError
    from railslip_sim.evaluation.fleet import METRICS, evaluate_one
    from railslip_sim.evaluation.metrics import run_metrics

    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    traces = run_closed_loop(cfg.make_plant(), make_law(values), dataclasses.replace(cfg.scenario, duration_s=0.8),
                             estimator=make_estimator(values))
    bag = bag_rerun.write_run_bag(traces, tmp_path / "bag", current_map(values))

    def two_joints(topic, i, typ, data):
        if topic != "/torque_command":
            return typ, data
        js = deserialize_message(data, JointState)
        msg = C.torque_commands_msg(C.stamp_ns(js), ["axle_1", "axle_2"], [1000.0, js.effort[0]])
        msg.header.frame_id = "base_link" if i == 7 else ""
        return typ, serialize_message(msg)

    two = rewrite(bag, tmp_path / "two", two_joints)
    with pytest.raises(LayoutError):
        E.traces_in_bulk(two, axle="axle_2")
    alone = run_metrics(E.traces_from_bag(two, axle="axle_2")[0])
    row = evaluate_one(str(two), axle="axle_2")
    assert row["status"] == "ok" and row["decoded"] == "per message", row
    assert alone.torque_total_variation_nm > 1e4
    for m in METRICS:
        assert row[m] == getattr(alone, m) or (row[m] != row[m] and getattr(alone, m) != getattr(alone, m)), m


@pytest.mark.parametrize("with_current", [False, True])
def test_a_joint_effort_controller_is_re_run_with_the_effort_as_the_node_takes_it(recorded, tmp_path, with_current):
    """torque_input joint_effort: the node takes T_N from wheel_speed's effort and needs no motor_current.
    The re-run does the same, and gives the commands of the recording's law (here the effort is the T_N the
    law got). Before, it decoded the wheel speed without its effort (T_N = 0 for the law: other commands,
    silently, when the bag also had a motor_current) or refused a bag without motor_current."""
    bag, values = recorded
    torque_of = current_map(values).torque_nm
    torques = {}
    for msg in BagReader(bag):
        if msg.topic == "/motor_current":
            m = deserialize_message(msg.data, Vector3Stamped)
            torques[C.stamp_ns(m)] = torque_of(m.vector.y, m.vector.x)  # (i_q, i_d): y, x

    def effort(topic, i, typ, data):
        if topic != "/wheel_speed":
            return typ, data
        js = deserialize_message(data, JointState)
        js.effort = [torques[C.stamp_ns(js)]]
        return typ, serialize_message(js)

    joint = rewrite(bag, tmp_path / "joint", effort)
    if not with_current:
        joint = drop(joint, tmp_path / "no_current", "/motor_current")
    result = bag_rerun.rerun(joint, {**values, "torque_input": "joint_effort"})
    assert result["compared"] == len(result["recorded"]) > 300
    assert result["max_difference_nm"] <= 1e-6, result["max_difference_nm"]


def drop(src, dst, topic):
    writer, seen = BagWriter(dst), set()
    for msg in BagReader(src):
        if msg.topic == topic:
            continue
        if msg.topic not in seen:
            seen.add(msg.topic)
            writer.add_topic(msg.topic, msg.type, [])
        writer.write(msg.topic, msg.log_time_ns, msg.data, msg.log_time_ns)
    writer.close()
    return dst


def test_evaluate_with_an_axle_the_commands_do_not_name_is_an_error(tmp_path, capsys):
    """`evaluate BAG --axle axle_9` on a bag whose commands are all for axle_1 (a typo, or the wrong
    axle of a vehicle): an error naming the axle and the joints there, exit 2. Before: with
    ground_truth in the bag the metrics were printed as if fine, with a torque total variation of
    0 N m (no command was taken), exit 0."""
    from railslip_sim.evaluation import bag_evaluation as E

    cfg = load_scenario(CONFIG / "ep07_sec3.yaml")
    values = load_params_file(CONFIG / "ep07_theorem3.yaml")
    traces = run_closed_loop(cfg.make_plant(), make_law(values), dataclasses.replace(cfg.scenario, duration_s=0.8),
                             estimator=make_estimator(values))
    bag = bag_rerun.write_run_bag(traces, tmp_path / "bag", current_map(values))
    for read in (E.traces_in_bulk, E.traces_per_message, E.traces_from_bag):
        with pytest.raises(BagError, match="no torque_command for joint 'axle_9' .*commands are for axle_1"):
            read(bag, axle="axle_9")
    assert E.evaluate_main([str(bag), "--axle", "axle_9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "'axle_9'" in err[0], err
    assert run_metrics_ok(E.traces_from_bag(bag)[0])  # axle_1, the default, as before


def run_metrics_ok(traces) -> bool:
    from railslip_sim.evaluation.metrics import run_metrics

    return run_metrics(traces).torque_total_variation_nm > 1e4
