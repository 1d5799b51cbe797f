# SPDX-License-Identifier: Apache-2.0
"""The drive ECU simulator's side of the command frame, on python-can's virtual bus (no ROS)."""

from __future__ import annotations

import can
import pytest

from cases import REPO
from railslip_msgs_py.gateways.can_codec import encode_frame, load_dbc, sample_time_us
from railslip_sim.gateways.can_drive_ecu import DbcQuantisedPlant, DriveEcu
from railslip_sim.scenarios.loader import load_scenario

DB = load_dbc()
COMMAND = DB.get_message_by_name("Axle1_Command")


def _msg(values: dict, alive: dict) -> can.Message:
    fid, data = encode_frame(COMMAND, values, alive)
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


def test_lockstep_takes_only_the_answer_to_its_cycle():
    cfg = load_scenario(REPO / "config" / "ep07_sec3.yaml")
    bus = can.Bus(interface="virtual", channel="test_drive_ecu")
    try:
        ecu = DriveEcu(cfg, bus, 1, mode="lockstep")
        ecu.k = 5
        alive: dict = {}
        t4, t5 = sample_time_us(4_000_000), sample_time_us(5_000_000)
        assert ecu._take_command(_msg({"TorqueCommand": 100.0, "SampleTime": t4}, alive)) is None
        assert ecu.rejected["not_this_cycle"] == 1  # e.g. a watchdog ramp stamped with the last step
        good = _msg({"TorqueCommand": 200.0, "SampleTime": t5}, alive)
        assert ecu._take_command(good) == 0 and ecu.commands[0] == pytest.approx(200.0)
        assert ecu._take_command(good) is None and ecu.rejected["alive_repeated"] == 1
        broken = _msg({"TorqueCommand": 300.0, "SampleTime": t5}, alive)
        broken.data = bytearray(broken.data)
        broken.data[0] ^= 0x01
        assert ecu._take_command(broken) is None and ecu.rejected["checksum"] == 1
        assert ecu.commands[0] == pytest.approx(200.0)  # nothing bad changed the applied command
    finally:
        bus.shutdown()


def test_dbc_quantised_plant_measures_within_half_a_quantum():
    cfg = load_scenario(REPO / "config" / "ep07_sec3.yaml")
    plant, quantised = cfg.make_plant(), DbcQuantisedPlant(cfg.make_plant())
    a, b = plant.measure(), quantised.measure()
    assert abs(a.wheel_speed_rad_s - b.wheel_speed_rad_s) <= 0.5e-6 + 1e-12
    assert abs(a.velocity_m_s - b.velocity_m_s) <= 0.5e-6 + 1e-12
    assert abs(a.accel_m_s2 - b.accel_m_s2) <= 0.5e-3 + 1e-12
    # the current is quantised at 2e-4 A; through the EP07 motor map (52.7 N m/A) that is 0.0053 N m
    assert abs(a.torque_nm - b.torque_nm) <= 0.5 * 2e-4 * 12.0 * 79.0 / 18.0 + 1e-9
    assert b.accel_m_s2 != a.accel_m_s2 and b.torque_nm != a.torque_nm  # quantised, not passed through


def test_the_command_line_names_the_bus_it_cannot_open_and_refuses_zero_axles(capsys):
    """`can_drive_sim --interface socketcan --channel can9` on a machine without that channel: one
    line naming the interface and channel (before: only "[Errno 97] Address family not supported by
    protocol"). `--axles 0` (and closed_loop_can's) is refused by the parser (before: closed_loop_can
    started its nodes and failed on the gateway's 'BYTE_ARRAY' parameter type)."""
    import pytest

    from railslip_sim.gateways import can_drive_ecu
    from railslip_sim.ros import can_experiment

    assert can_drive_ecu.main(["--interface", "socketcan", "--channel", "nosuchcan9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot open CAN interface 'socketcan' channel 'nosuchcan9': "), err
    for main in (can_drive_ecu.main, can_experiment.main):
        with pytest.raises(SystemExit) as stop:
            main(["--axles", "0"])
        assert stop.value.code == 2 and "--axles must be >= 1, got 0" in capsys.readouterr().err
