"""The ground-station link: a pymavlink client sees a real vehicle (first part of issue 4)."""
from __future__ import annotations

import socket

import yaml

from flightstack.link.mavio import mavlink
from sitl.fly import load_scenario
from sitl.launch import fly_mavlink, free_udp_port


def test_ground_station_sees_a_quadrotor_and_can_change_a_rate(tmp_path):
    data = yaml.safe_load(load_scenario("flight_nofault").path.read_text())
    data["scenario"]["duration_s"] = 6.0
    sc = tmp_path / "sc.yaml"
    sc.write_text(yaml.safe_dump(data))
    port = free_udp_port()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", port))
    gcs.setblocking(False)
    me = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    parser.robust_parsing = True
    seen = {"by_type": {}, "stack": None, "asked": False, "acks": [], "att_times": [], "version": 0}

    def poll(elapsed, plant, stack):
        while True:
            try:
                data, addr = gcs.recvfrom(65536)
            except BlockingIOError:
                break
            seen["stack"] = addr
            for m in parser.parse_buffer(data) or []:
                t = m.get_type()
                seen["by_type"][t] = seen["by_type"].get(t, 0) + 1
                if t == "HEARTBEAT":
                    seen["hb"] = m
                elif t == "COMMAND_ACK":
                    seen["acks"].append((m.command, m.result))
                elif t == "ATTITUDE":
                    seen["att_times"].append(m.time_boot_ms)
                elif t == "AUTOPILOT_VERSION":
                    seen["version"] += 1
        if seen["stack"] and not seen["asked"] and len(seen["att_times"]) > 20:
            seen["asked"] = True
            seen["switch_ms"] = seen["att_times"][-1]
            for cmd in (mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                             mavlink.MAVLINK_MSG_ID_ATTITUDE, 100000, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                             mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_PARACHUTE, 0, 0, 0, 0, 0, 0, 0, 0),
                        mavlink.MAVLink_hil_sensor_message(0, 0, 0, 0, 9, 9, 9, 0, 0, 0, 0, 0, 0, 0, 0x3F, 0)):
                gcs.sendto(cmd.pack(me), seen["stack"])

    res = fly_mavlink(str(sc), tmp_path / "f", timeout_s=120, gcs=f"127.0.0.1:{port}", while_flying=poll)
    hb = seen["hb"]
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    assert hb.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1 and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    for t in ("SYS_STATUS", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW"):
        assert seen["by_type"].get(t, 0) > 0, t
    # every command answered; the interval change took effect (50 Hz -> 10 Hz of simulated time)
    assert (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_ACCEPTED) in seen["acks"]
    assert (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_ACCEPTED) in seen["acks"]
    assert (mavlink.MAV_CMD_DO_PARACHUTE, mavlink.MAV_RESULT_UNSUPPORTED) in seen["acks"]
    assert seen["version"] == 1
    before = [t for t in seen["att_times"] if t <= seen["switch_ms"]]
    after = [t for t in seen["att_times"] if t > seen["switch_ms"] + 200]
    assert 19 <= min(b - a for a, b in zip(before, before[1:])) <= 21     # 50 Hz on a 512 Hz tick grid
    assert min(b - a for a, b in zip(after, after[1:])) >= 98            # 10 Hz
    # the sensor message on the ground-station port was ignored and counted; the flight ended normally
    assert res["flightstack"]["gcs"]["sensor_messages_ignored"] == 1
    assert res["sitl"]["stop_reason"] == "end of flight"
