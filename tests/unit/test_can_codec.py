# SPDX-License-Identifier: Apache-2.0
"""The CAN codec without ROS: the shipped DBC against the contract, the end-to-end rules, the
plausibility checks and the quantisation of the DBC scaling."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_msgs_py.gateways import can_parameters as GP
from railslip_msgs_py.gateways.can_codec import (
    REJECT_REASONS,
    Backoff,
    CanCodec,
    CommandScheduler,
    GatewayConfigError,
    SignalMap,
    classic_bus_load,
    crc8_j1850,
    encode_frame,
    load_dbc,
)

DB = load_dbc()


def make_codec(n_axles: int = 1, **overrides) -> CanCodec:
    values = {**GP.defaults(), **overrides}
    joints = [f"axle_{i}" for i in range(1, n_axles + 1)]
    signal_map = SignalMap.from_patterns(joints, [j if n_axles > 1 else "" for j in joints],
                                         range(1, n_axles + 1), GP.patterns(values))
    return CanCodec(DB, signal_map)


def frame(name: str, values: dict, alive: dict) -> tuple[int, bytes]:
    return encode_frame(DB.get_message_by_name(name), values, alive)


def test_crc8_j1850_check_value_and_single_bit_errors():
    # the catalogued check value of CRC-8/SAE-J1850 over "123456789"
    assert crc8_j1850(b"123456789") == 0x4B
    data = bytes(range(9))
    ref = crc8_j1850(data)
    for bit in range(8 * len(data)):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 1 << (bit % 8)
        assert crc8_j1850(bytes(flipped)) != ref


def test_shipped_dbc_frames_have_alive_and_checksum_in_the_last_byte():
    for message in DB.messages:
        names = {s.name for s in message.signals}
        assert {"Alive", "Checksum"} <= names, message.name
        crc = message.get_signal_by_name("Checksum")
        assert (crc.start, crc.length, message.length) == (56, 8, 8)
        # 1 kHz, the control period of the Sec. 3 run; i_d and the drive state at 100 Hz
        assert message.cycle_time == (10 if message.name.endswith("_Status") else 1), message.name


@settings(max_examples=200, deadline=None)
@given(omega=st.floats(-130, 130), i_q=st.floats(-1600, 1600), i_d=st.floats(-1600, 1600))
def test_feedback_round_trip_within_half_a_quantum(omega, i_q, i_d):
    codec = make_codec()
    alive: dict = {}
    fid, data = frame("Axle1_Feedback", {"WheelSpeed": omega, "CurrentQ": i_q}, alive)
    out = codec.decode(fid, data, 1.0)
    assert out is not None and out.axle == 0
    assert abs(out.axle_fields["wheel_speed_rad_s"] - omega) <= 0.5e-6 + 1e-9  # scale 1e-6 rad/s
    assert abs(out.axle_fields["motor_current_q_a"] - i_q) <= 1e-4 + 1e-9  # scale 2e-4 A
    out = codec.decode(*frame("Axle1_Status", {"CurrentD": i_d, "DriveStatus": 2}, alive), 1.0)
    assert abs(out.axle_fields["motor_current_d_a"] - i_d) <= 0.025 + 1e-9
    assert out.axle_fields["drive_status"] == 2


def test_each_bad_input_is_rejected_with_its_reason_and_gives_no_field():
    codec = make_codec()
    alive: dict = {}
    fid, good = frame("Axle1_Feedback", {"WheelSpeed": 17.0, "CurrentQ": 500.0}, alive)
    assert codec.decode(fid, good, 0.0) is not None
    cases = {
        "unknown_id": (0x7FF, good),
        "wrong_dlc": (fid, good[:7]),
        "checksum": (fid, bytes([good[0] ^ 0x01]) + good[1:]),
        "alive_repeated": (fid, good),  # the same counter again: a frozen sender
        "not_mapped": frame("Axle3_Feedback", {"WheelSpeed": 1.0}, alive),
    }
    for reason, (i, data) in cases.items():
        before = codec.rejected_total()
        assert codec.decode(i, data, 0.0) is None, reason
        assert codec.rejected_total() == before + 1
        assert sum(codec.rejected[reason].values()) == 1, reason
    # out of range: a raw pattern beyond the DBC's [-160, 160] rad/s, with a valid CRC and counter
    message = DB.get_message_by_name("Axle1_Feedback")
    raw = bytearray(message.encode({"WheelSpeed": 132_000_000, "CurrentQ": 0, "Alive": 5, "Checksum": 0},
                                   scaling=False, strict=False))  # 132 rad/s: fits 28 bits, beyond [-130, 130]
    raw[7] = crc8_j1850(fid.to_bytes(2, "little") + bytes(raw[:7]))
    assert codec.decode(fid, bytes(raw), 0.0) is None
    assert codec.rejected["out_of_range"]["Axle1_Feedback"] == 1
    assert codec.decode(fid, b"\0" * 8, 0.0, is_error_frame=True) is None
    assert sum(codec.rejected["error_frame"].values()) == 1
    assert set(codec.rejected) <= set(REJECT_REASONS)
    assert codec.accepted["Axle1_Feedback"] == 1  # only the first good frame


def test_skipped_alive_counter_counts_lost_frames_and_uses_the_frame():
    codec = make_codec()
    alive: dict = {}
    fid, data = frame("VehicleReference", {"VehicleSpeed": 10.0}, alive)
    codec.decode(fid, data, 0.0)
    for _ in range(3):  # three frames lost on the way
        frame("VehicleReference", {"VehicleSpeed": 10.0}, alive)
    fid, data = frame("VehicleReference", {"VehicleSpeed": 10.5}, alive)
    out = codec.decode(fid, data, 0.004)
    assert out is not None and out.vehicle["vehicle_velocity_m_s"] == pytest.approx(10.5)
    assert codec.alive_skipped["VehicleReference"] == 3


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8))
def test_random_frames_are_rejected_or_decoded_inside_the_dbc_ranges(arbitration_id, data):
    codec = make_codec(n_axles=4)
    out = codec.decode(arbitration_id, data, 0.0)
    if out is None:
        assert codec.rejected_total() == 1
        return
    message = DB.get_message_by_frame_id(arbitration_id)
    assert len(data) == message.length and crc8_j1850(arbitration_id.to_bytes(2, "little") + data[:7]) == data[7]
    for value in (*out.vehicle.values(), *out.axle_fields.values()):
        assert math.isfinite(value)
    limits = {s.name: (s.minimum, s.maximum) for s in message.signals}
    decoded = message.decode(data, decode_choices=False)
    for name, value in decoded.items():
        lo, hi = limits[name]
        assert lo <= value <= hi


def test_command_frame_encodes_with_counter_and_checksum_and_refuses_what_it_cannot_send():
    codec = make_codec(n_axles=2)
    fid, data = codec.encode_command(1, 12345.678)
    assert fid == DB.get_message_by_name("Axle2_Command").frame_id
    values = DB.decode_message(fid, data)
    assert values["TorqueCommand"] == pytest.approx(12345.68, abs=0.005)
    assert data[7] == crc8_j1850(fid.to_bytes(2, "little") + data[:7])
    counters = [DB.decode_message(*codec.encode_command(1, 0.0))["Alive"] for _ in range(17)]
    assert counters == [(1 + k) % 16 for k in range(17)]
    for bad in (math.nan, math.inf, 80_000.5, -1e6):
        with pytest.raises(ValueError):
            codec.encode_command(0, bad)


def test_missing_frames_are_named_after_missing_after_cycles():
    codec = make_codec()
    assert {name for name, age in codec.missing(0.0)} == {"Sync", "VehicleReference", "SlipSetpoint",
                                                          "Axle1_Feedback", "Axle1_Status"}
    alive: dict = {}
    for name, vals in (("Sync", {"BusTime": 0}), ("VehicleReference", {"VehicleSpeed": 10.0}),
                       ("SlipSetpoint", {"DesiredSlip": 0.1}), ("Axle1_Feedback", {"WheelSpeed": 17.0}),
                       ("Axle1_Status", {"DriveStatus": 2})):
        assert codec.decode(*frame(name, vals, alive), 1.000) is not None
    assert codec.missing(1.002) == []  # 2 ms < 3 cycles of 1 ms
    codec.decode(*frame("Axle1_Feedback", {"WheelSpeed": 17.0}, alive), 1.004)
    missing = dict(codec.missing(1.0045))
    assert set(missing) == {"Sync", "VehicleReference", "SlipSetpoint"}  # Axle1_Status: 10 ms cycle, 30 ms
    assert missing["Sync"] == pytest.approx(0.0045)


def test_map_errors_say_what_to_change():
    values = GP.patterns(GP.defaults())
    with pytest.raises(GatewayConfigError, match="no frame 'Axle9_Feedback'"):
        CanCodec(DB, SignalMap.from_patterns(["a"], [""], [9], values))
    with pytest.raises(GatewayConfigError, match="no signal 'Speed'"):
        CanCodec(DB, SignalMap.from_patterns(["a"], [""], [1], {**values,
                                                                "wheel_speed_rad_s": "Axle{n}_Feedback.Speed"}))
    with pytest.raises(GatewayConfigError, match="own namespace"):
        SignalMap.from_patterns(["a", "b"], ["", ""], [1, 2], values)
    with pytest.raises(GatewayConfigError, match="one frame, one axle"):
        CanCodec(DB, SignalMap.from_patterns(["a"], [""], [1], {**values,
                                                                "motor_current_d_a": "VehicleReference.VehicleAccel"}))
    assert GP.validate({"publish_clock": True}) == ["publish_clock needs stamp_source bus_time"]
    assert GP.validate({"bus.interface": "serial"})[0].startswith("bus.interface must be one of")


def test_backoff_doubles_to_its_cap_and_resets():
    b = Backoff(0.1, 1.0)
    assert [b.next_delay_s() for _ in range(6)] == pytest.approx([0.1, 0.2, 0.4, 0.8, 1.0, 1.0])
    b.reset()
    assert b.next_delay_s() == 0.1


def test_cyclic_commands_stop_after_the_timeout_and_are_never_invented():
    sched = CommandScheduler(rate_hz=1000.0, timeout_s=0.05)
    assert sched.due(0.0) == []  # nothing received: nothing sent
    assert sched.on_command(0, 100.0, 0.0) is False
    assert sched.due(0.049) == [(0, 100.0)]
    assert sched.due(0.051) == [] and sched.timed_out == {0}
    assert CommandScheduler(rate_hz=0.0).on_command(0, 1.0, 0.0) is True


def test_bus_load_of_four_axles_at_1_khz_exceeds_classic_can():
    """Worked example of the docs: 3 vehicle frames + 4 feedback + 4 command frames of 8 bytes at
    1 kHz. A worst-case 8-byte standard frame is 47 + 64 + 24 = 135 bits."""
    names = ["Sync", "VehicleReference", "SlipSetpoint"] + [f"Axle{n}_{k}" for n in range(1, 5)
                                                            for k in ("Feedback", "Command")]
    load = classic_bus_load(DB, {n: 1000.0 for n in names}, 1_000_000)
    assert load == pytest.approx(11 * 135 * 1000 / 1e6)
    assert load > 1.0
    one_axle = classic_bus_load(DB, {n: 1000.0 for n in names[:3] + ["Axle1_Feedback", "Axle1_Command"]}, 500_000)
    assert one_axle == pytest.approx(5 * 135 * 1000 / 5e5)


def test_command_frame_carries_the_stamp_as_sample_time():
    codec = make_codec()
    for stamp_ns in (0, 1_234_567_000, 17_000_000_000, 2**40):
        values = DB.decode_message(*codec.encode_command(0, 1.0, stamp_ns))
        assert values["SampleTime"] == (stamp_ns // 1000) % (1 << 24)


# -- wheel_speed's effort: T_N,i per axle for one controller serving N axles ---------------------
def test_a_shared_namespace_needs_an_effort_source_and_the_torque_must_come_from_the_wheel_speed_frame():
    values = GP.defaults()
    joints = [f"axle_{i}" for i in range(1, 5)]
    with pytest.raises(GatewayConfigError, match="wheel_speed_effort to motor_map or signal"):
        SignalMap.from_patterns(joints, [""], range(1, 5), GP.patterns(values))
    shared = SignalMap.from_patterns(joints, [""], range(1, 5), GP.patterns(values), effort="motor_map")
    assert shared.groups() == {"": (0, 1, 2, 3)} and [a.namespace for a in shared.axles] == [""] * 4
    assert SignalMap.from_patterns(joints, joints, range(1, 5), GP.patterns(values)).groups() == {
        j: (i,) for i, j in enumerate(joints)}
    with pytest.raises(GatewayConfigError, match="needs map.motor_torque_nm"):
        SignalMap.from_patterns(joints, [""], range(1, 5), GP.patterns(values), effort="signal")
    # i_q from another frame than the wheel speed: the effort would be another cycle's torque
    elsewhere = GP.patterns({**values, "map.motor_current_q_a": "Axle{n}_Status.CurrentD"})
    with pytest.raises(GatewayConfigError, match="must be in the wheel speed's frame"):
        SignalMap.from_patterns(joints, [""], range(1, 5), elsewhere, effort="motor_map")
    torque = GP.patterns({**values, "map.motor_torque_nm": "Axle{n}_Status.CurrentD"})
    with pytest.raises(GatewayConfigError, match="must be in the wheel speed's frame"):
        SignalMap.from_patterns(joints, [""], range(1, 5), torque, effort="signal")
    assert GP.validate({"wheel_speed_effort": "signal"}) == [
        "wheel_speed_effort signal needs map.motor_torque_nm (the drive's torque signal)"]
    assert GP.validate({"wheel_speed_effort": "held"})  # not a choice
    assert GP.validate({"motor.gear_efficiency": 1.5})  # the controller's own range


@settings(max_examples=200, deadline=None)
@given(i_q=st.floats(-1600.0, 1600.0), i_d=st.floats(-1600.0, 1600.0), pmsm=st.booleans())
def test_the_effort_is_the_controllers_motor_map_of_the_frames_currents(i_q, i_d, pmsm):
    """motor_map: T_N = CurrentToTorque.torque_nm(i_q, i_d), the same object and arithmetic the
    controller applies with torque_input motor_current (one copy of the map)."""
    from railslip_control.runtime.parameters import current_map
    from railslip_msgs_py.gateways.can_codec import ReportedTorque

    values = {**GP.defaults(), "motor.type": "pmsm" if pmsm else "linear", "motor.inductance_d_h": 2e-3}
    motor = GP.motor_map(values)
    assert motor == current_map(values)
    rt = ReportedTorque("motor_map", motor, 1, current_d_max_age_s=0.03)
    rt.on_current_d(0, i_d, 10.0)
    torque, why = rt.torque_nm(0, {"motor_current_q_a": i_q}, 10.02)
    assert why == "" and torque == motor.torque_nm(i_q, i_d if pmsm else 0.0)


def test_a_stale_or_missing_current_d_gives_no_pmsm_torque_and_the_linear_map_needs_none():
    from railslip_control.models.motor_torque import CurrentToTorque
    from railslip_msgs_py.gateways.can_codec import ReportedTorque

    pmsm = ReportedTorque("motor_map", CurrentToTorque("pmsm", inductance_d_h=2e-3), 2, current_d_max_age_s=0.03)
    assert pmsm.torque_nm(0, {"motor_current_q_a": 100.0}, 1.0) == (None, "current_d_never_received")
    pmsm.on_current_d(0, -50.0, 1.0)
    assert pmsm.torque_nm(0, {"motor_current_q_a": 100.0}, 1.029)[0] == CurrentToTorque(
        "pmsm", inductance_d_h=2e-3).torque_nm(100.0, -50.0)
    assert pmsm.torque_nm(0, {"motor_current_q_a": 100.0}, 1.031) == (None, "current_d_stale")  # never held
    assert pmsm.torque_nm(1, {"motor_current_q_a": 100.0}, 1.0) == (None, "current_d_never_received")
    assert pmsm.torque_nm(1, {"motor_current_q_a": 100.0}, 1.0, d_mapped=False)[1] == ""  # i_d not on the bus: 0
    linear = ReportedTorque("motor_map", CurrentToTorque(), 1, current_d_max_age_s=0.03)
    assert linear.torque_nm(0, {"motor_current_q_a": 100.0}, 5.0) == (CurrentToTorque().torque_nm(100.0), "")
    signal = ReportedTorque("signal", None, 1)
    assert signal.torque_nm(0, {"motor_torque_nm": -1234.5}, 0.0) == (-1234.5, "")
    assert not ReportedTorque("none", None, 1).enabled
    with pytest.raises(GatewayConfigError):
        ReportedTorque("motor_map", None, 1)
