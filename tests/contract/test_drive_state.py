# SPDX-License-Identifier: Apache-2.0
"""The bundled drive_state input: layout by name, clear errors, and the controller core takes the
same steps from it as from the separate topics."""

import math

import pytest
from cases import CONFIG
from hypothesis import given, settings
from hypothesis import strategies as st

from railslip_control.runtime.core import ControllerCore
from railslip_control.runtime.parameters import load_params_file
from railslip_msgs_py.contract import messages as C


def test_drive_state_round_trip_by_name_in_any_order():
    t = 7_000_123_456
    msg = C.drive_state_msg(t, 17.6, velocity_m_s=10.0, accel_m_s2=3.0, current_q_a=760.0, current_d_a=-20.0,
                            desired_slip=0.1, desired_slip_rate_1_s=0.5)
    assert type(msg).__name__ == "JointState" and list(msg.name) == list(C.DRIVE_STATE_FIELDS)
    assert not msg.velocity and not msg.effort
    drive = C.DriveStateDecoder()(msg)
    assert drive.stamp_ns == t
    assert drive.wheel_speed == C.Sample(t, 17.6)
    assert drive.vehicle_velocity == C.Sample(t, 10.0)
    assert drive.vehicle_acceleration == C.Sample(t, 3.0)
    assert drive.motor_current == C.Sample(t, 760.0, -20.0)  # as motor_current_from_msg: value i_q, extra i_d
    assert drive.desired_slip == C.Sample(t, 0.1, 0.5)
    # a gateway may order the entries as it likes: found by name
    shuffled = C.named_vector_msg(t, tuple(reversed(C.DRIVE_STATE_FIELDS)),
                                  list(reversed([17.6, 10.0, 3.0, -20.0, 760.0, 0.1, 0.5])))
    assert C.DriveStateDecoder()(shuffled) == drive


def test_entries_left_out_were_not_sampled():
    decode = C.DriveStateDecoder()
    drive = decode(C.drive_state_msg(5, 17.6, velocity_m_s=10.0, current_q_a=700.0))
    assert drive.vehicle_acceleration is None and drive.desired_slip is None
    assert drive.motor_current == C.Sample(5, 700.0, 0.0)
    # the decoder caches the layout per name list; a new layout is worked out again
    drive = decode(C.drive_state_msg(6, 17.7, accel_m_s2=2.0))
    assert drive.vehicle_velocity is None and drive.vehicle_acceleration == C.Sample(6, 2.0)


@pytest.mark.parametrize("names, values, match", [
    (("velocity_m_s",), [10.0], "no 'wheel_speed_rad_s' entry"),
    (("wheel_speed_rad_s", "velocity_ms"), [1.0, 2.0], "unknown entries \\['velocity_ms'\\]"),
    (("wheel_speed_rad_s", "wheel_speed_rad_s"), [1.0, 2.0], "repeated"),
    (("wheel_speed_rad_s", "current_q_a"), [1.0, 2.0], "current_d_a and current_q_a come together"),
    (("wheel_speed_rad_s", "desired_slip"), [1.0, 0.1], "desired_slip and desired_slip_rate_1_s"),
    (("wheel_speed_rad_s", "velocity_m_s"), [1.0], "2 names but 1 values"),
])
def test_contract_errors(names, values, match):
    msg = C.named_vector_msg(0, names, values[:1])
    msg.position = values
    with pytest.raises(C.ContractError, match=match):
        C.DriveStateDecoder()(msg)


def test_reused_outgoing_messages_are_refilled_not_rebuilt():
    msg = C.torque_command_msg(0, 1.0)
    assert C.set_torque_command(msg, 2_500_000_000, -3.0) is msg
    assert C.torque_command_from_msg(msg) == C.Sample(2_500_000_000, -3.0)
    with pytest.raises(C.ContractError, match="refusing"):
        C.set_torque_command(msg, 0, math.inf)
    vec = C.named_vector_msg(0, ("a", "b"), (0.0, 0.0))
    assert C.named_vector_from_msg(C.set_named_vector(vec, 9, (1.0, 2.0))) == {"a": 1.0, "b": 2.0}
    assert C.stamp_ns(vec) == 9


optional = st.one_of(st.none(), st.floats(-1e3, 1e3))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10**12), st.floats(-1e3, 1e3), optional, optional, optional, optional,
                          optional, optional), min_size=1, max_size=12))
def test_drive_state_encoder_equals_a_new_message_each_sample(samples):
    """The simulator's reused drive_state (DriveStateEncoder) is, sample after sample, the message
    drive_state_msg builds from scratch: same names, values and stamp, also when the entries given
    change from one sample to the next (a dropped sensor sample: a new layout, never the old names)."""
    encoder = C.DriveStateEncoder()
    for sample in samples:
        got, want = encoder(*sample), C.drive_state_msg(*sample)
        assert list(got.name) == list(want.name)
        assert list(got.position) == list(want.position)
        assert C.stamp_ns(got) == C.stamp_ns(want) == sample[0] and got.header.frame_id == want.header.frame_id
    encoder = C.DriveStateEncoder()  # the same entries given: refilled, not rebuilt
    assert encoder(0, 1.0, 2.0) is encoder(1, 3.0, 4.0) is not encoder(2, 3.0)


def _core(law: str = "theorem6") -> ControllerCore:
    values = load_params_file(CONFIG / f"ep07_{law}.yaml")
    values.update(start_enabled=True)
    return ControllerCore(values)


sample_values = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([math.nan, math.inf]))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(sample_values, st.floats(0.5, 60.0), st.floats(-5, 5), st.floats(-2e3, 2e3),
                          st.floats(-0.3, 0.3), st.booleans()), min_size=1, max_size=40))
def test_core_steps_from_drive_state_as_from_the_separate_topics(samples):
    """Same inputs, once as drive_state and once on the separate topics (velocity, current,
    acceleration, desired slip, then the trigger): identical steps, including rejected non-finite
    wheel speeds and left-out accelerations."""
    bundled, separate = _core(), _core()
    out_b, out_s = [], []
    for k, (omega, v, a, i_q, s_d, has_accel) in enumerate(samples, start=1):
        t = k * 1_000_000
        accel = a if has_accel else None
        out_b += bundled.offer_drive_state(C.DriveStateDecoder()(C.drive_state_msg(
            t, omega, v, accel, i_q, 0.0, s_d, 0.0)))
        separate.offer(C.VEHICLE_VELOCITY, C.Sample(t, v))
        separate.offer(C.MOTOR_CURRENT, C.Sample(t, i_q, 0.0))
        if accel is not None:
            separate.offer(C.VEHICLE_ACCELERATION, C.Sample(t, a))
        separate.offer(C.DESIRED_SLIP, C.Sample(t, s_d, 0.0))
        out_s += separate.offer(C.WHEEL_SPEED, C.Sample(t, omega))
    def plain(outs):  # NaN-safe comparison (a state holds NaN where a law has no such field)
        return [(o.stamp_ns, repr(o.command_nm), o.status, tuple(map(repr, o.state))) for o in outs]
    assert plain(out_b) == plain(out_s)
    assert dict(bundled.monitor.rejected) == dict(separate.monitor.rejected)
