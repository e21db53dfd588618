"""The hot lane (``flightstack.mavlink.wire``) and the link's fast paths: packets framed from value
arrays are byte for byte pymavlink's, scanned packets unpack to the values they were made of,
the scan's verdicts (CRC, unknown id, plain) are right, and a datagram taken by the fast lane
is counted and logged as the general path would."""
import math
import random
import re
import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flightstack.plant_link import rotor_command
from flightstack.mavlink import wire
from flightstack.mavlink.codec import Codec, Fields
from flightstack.mavlink.protocol import CRC_EXTRA, HEADER_LEN, layout
from flightstack.mavlink.signing import Signing
from flightstack.mavlink.tlog import TlogWriter
from flightstack.mavlink.udp import MavUdp
from support import loopback_barrier, random_wire_values, struct_args, tlog_records
from flightstack.mavlink.messages import (IMU_REFUSED, IMU_REPEAT, att_pos_mocap_values, controls_from_speeds,
                                        esc_rpm, hil_sensor_values, imu_from_hil_sensor, pose_from_att_pos_mocap)

ALL_TYPES = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.msgname)
def test_framed_from_values_like_pymavlink_and_back(cls):
    rng = random.Random(cls.id)
    lay = layout(cls)
    assert lay.size == cls.unpacker.size and lay.n_values == sum(
        int(c or 1) for c, _ in re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format))
    ref, hot = Codec(7, 3), Codec(7, 3)
    kinds, tables = wire.hot_lane_tables([lay])
    for _ in range(3):
        vals = random_wire_values(cls, rng)
        pkt = hot.encode_array(lay, np.array(vals, dtype=float))
        assert pkt == ref.encode_values(cls, *struct_args(cls, vals))
        buf = np.frombuffer(pkt, dtype=np.uint8)
        records = np.zeros((4, len(wire.RECORD_FIELDS)), dtype=np.int64)
        values, counts = np.zeros(300), np.zeros(len(kinds), dtype=np.int64)
        k, end, used, plain, full = wire.kernels()["scan"](buf, 0, len(pkt), CRC_EXTRA, kinds, tables, 7,
                                                       True, records, values, counts, np.zeros(0), -1)
        assert (k, end, used, plain, full) == (1, len(pkt), lay.n_values, True, False)
        assert records[0, 2] == cls.id and records[0, 3] == wire.PACKET_HOT and counts[cls.id] == 1
        assert values[:lay.n_values].tolist() == [float(v) for v in vals]


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.msgname)
def test_the_tlog_dtype_reads_what_the_wire_table_packs(cls):
    rng = random.Random(cls.id)
    lay = layout(cls)
    vals = random_wire_values(cls, rng)
    pkt = Codec(7, 3).encode_array(lay, np.array(vals, dtype=float))
    payload = pkt[HEADER_LEN:HEADER_LEN + pkt[1]].ljust(lay.size, b"\0")      # MAVLink 2 truncation undone
    record = np.frombuffer(payload, dtype=lay.dtype)[0]
    for name, sl in lay.index.items():
        if lay.dtype[name].kind == "S":                                     # char[n]: trailing zeros cut
            assert record[name] == bytes(int(v) for v in vals[sl]).rstrip(b"\0")
        else:
            assert np.ravel(record[name]).astype(float).tolist() == [float(v) for v in vals[sl]]


def _scan(data: bytes, kinds, tables, accept=-1, plain_ok=True):
    buf = np.frombuffer(data, dtype=np.uint8)
    records = np.zeros((16, len(wire.RECORD_FIELDS)), dtype=np.int64)
    values, counts = np.zeros(512), np.zeros(len(kinds), dtype=np.int64)
    k, end, used, plain, full = wire.kernels()["scan"](buf, 0, len(data), CRC_EXTRA, kinds, tables,
                                                   accept, plain_ok, records, values, counts, np.zeros(0), -1)
    return k, end, plain, records[:k, 3].tolist(), counts


SENSOR = layout(mavlink.MAVLink_hil_sensor_message)
TRUTH = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


def _datagram(codec=None):
    c = codec or Codec(100, 1)
    truth = c.encode(mavlink.MAVLink_hil_state_quaternion_message(5, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                                  0, 0, 0, 0, 0))
    sensor = c.encode_array(SENSOR, np.arange(SENSOR.n_values, dtype=float))
    return truth, sensor


def test_the_scan_tells_good_from_bad_and_plain_from_not():
    kinds, tables = wire.hot_lane_tables([SENSOR], [TRUTH])
    truth, sensor = _datagram()
    k, end, plain, status, counts = _scan(truth + sensor, kinds, tables, accept=100)
    assert (k, end, plain, status) == (2, len(truth + sensor), True, [wire.PACKET_OK, wire.PACKET_HOT])
    assert counts[TRUTH] == 1 and counts[SENSOR.msg_id] == 1
    bad = bytearray(sensor)
    bad[-1] ^= 0xFF
    unknown = bytearray(truth)
    unknown[7:10] = (0xFF, 0xFF, 0x00)            # message id 65535: none
    for data, want_status in ((truth + bytes(bad), [wire.PACKET_OK, wire.PACKET_BAD_CRC]),
                              (bytes(unknown) + sensor, [wire.PACKET_UNKNOWN_ID, wire.PACKET_HOT])):
        k, end, plain, status, counts = _scan(data, kinds, tables, accept=100)
        assert status == want_status and not plain and not counts.any()     # counted only when plain
    assert not _scan(truth + sensor, kinds, tables, accept=42)[2]              # another system
    assert not _scan(truth + sensor, kinds, tables, plain_ok=False)[2]         # a signed link
    other = Codec(100, 1).encode(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3))
    assert not _scan(other + sensor, kinds, tables)[2]                           # not hot, not log-only
    k, end, plain, _, _ = _scan(truth + sensor + b"\x00junk", kinds, tables)    # a tail to parse byte-wise
    assert (k, end, plain) == (2, len(truth + sensor), False)
    k, end, plain, _, _ = _scan((truth + sensor)[:-3], kinds, tables)           # cut short
    assert (k, end, plain) == (1, len(truth), False)


@pytest.fixture
def link(tmp_path):
    tlog = TlogWriter(tmp_path / "x.tlog")
    a = MavUdp(None, None, 1, 1, accept_system=100, tlog=tlog, clock_us=lambda: 42, hot_types=("HIL_SENSOR",),
               log_only_types=("HIL_STATE_QUATERNION",))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    yield a, tx, tlog
    tx.close()
    a.close()


def _read(tlog):
    tlog.sync()
    return tlog_records(tlog.path)


def test_the_fast_lane_counts_and_logs_as_the_general_path(link):
    a, tx, tlog = link
    truth, sensor = _datagram()
    values = np.zeros(SENSOR.n_values)
    tx.sendto(truth + sensor, a.address)
    assert a.wait(1.0, spin_s=0.01)
    assert a.receive_single(SENSOR, values) is None
    assert values.tolist() == list(range(SENSOR.n_values))
    tx.sendto(truth + sensor, a.address)                    # the same through the general path
    assert a.wait(1.0)
    msgs = a.receive()
    assert len(msgs) == 1 and type(msgs[0]) is Fields and msgs[0].values.tolist() == values.tolist()
    assert msgs[0].xgyro == 4.0 and msgs[0].time_usec == 0.0
    assert _read(tlog) == [(42, truth), (42, sensor)] * 2                       # datagram order
    st = a.stats.as_dict()
    assert st["by_type"] == {"HIL_STATE_QUATERNION": 2, "HIL_SENSOR": 2} and st["packets"] == 4


def test_the_fast_lane_hands_anything_else_to_the_general_path(link):
    a, tx, tlog = link
    truth, sensor = _datagram()
    mocap = Codec(100, 1).encode(mavlink.MAVLink_att_pos_mocap_message(1, [1, 0, 0, 0], 1, 2, 3, [0.0] * 21))
    values = np.zeros(SENSOR.n_values)
    for data in (mocap + truth + sensor,                     # another message: the general path
                 truth + sensor + b"garbage",                # garbage after the packets
                 _datagram(Codec(99, 1))[1]):                # from another system
        tx.sendto(data, a.address)
        assert a.wait(1.0)
        got = a.receive_single(SENSOR, values, log=False)
        assert isinstance(got, list)
    st = a.stats
    assert st.wrong_system == 1 and st.garbage >= 1
    assert st.as_dict()["by_type"] == {"ATT_POS_MOCAP": 1, "HIL_STATE_QUATERNION": 2, "HIL_SENSOR": 2}
    a.log_received()                                          # log=False: kept, then written in order
    assert [p for _, p in _read(tlog)] == [mocap, truth, sensor, truth, sensor]


def test_a_signed_link_takes_no_fast_lane_for_unsigned_packets(tmp_path):
    key = bytes(range(32))
    a = MavUdp(None, None, 1, 1, accept_system=100, signing=Signing(key, 1), hot_types=("HIL_SENSOR",),
               log_only_types=("HIL_STATE_QUATERNION",))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        truth, sensor = _datagram()
        tx.sendto(truth + sensor, a.address)
        assert a.wait(1.0)
        assert a.receive_single(SENSOR, np.zeros(SENSOR.n_values)) == []
        # the first unsigned packet is refused and the rest of its datagram dropped
        assert a.stats.unsigned == 1 and a.stats.cut_after_refusal == 1 and a.stats.packets == 0
        tx.sendto(b"".join(_datagram(Codec(100, 1, Signing(key, 2)))), a.address)
        assert a.wait(1.0)
        got = a.receive_single(SENSOR, np.zeros(SENSOR.n_values))
        assert [m.get_type() for m in got] == ["HIL_SENSOR"] and a.stats.packets == 2
    finally:
        tx.close()
        a.close()


def test_tlog_insert_puts_records_before_what_came_after_the_mark(tmp_path):
    t = TlogWriter(tmp_path / "m.tlog")
    t.write(1, b"a")
    mark = t.mark()
    t.write(3, b"c")
    t.insert(mark, 2, [b"b1", b"b2"])
    t.sync()
    raw = open(t.path, "rb").read()
    assert raw == b"".join(s.to_bytes(8, "big") + p for s, p in ((1, b"a"), (2, b"b1"), (2, b"b2"), (3, b"c")))
    assert t.records == 4
    t.close()


def test_message_values_and_their_inverses():
    imu = np.array([0.1, -0.2, 0.3, 1.0, 2.0, -9.8])
    v = np.zeros(SENSOR.n_values)
    hil_sensor_values(1953, imu, v)
    got = np.zeros(6)
    assert imu_from_hil_sensor(v, -1, got) == 1953 and got.tolist() == imu.tolist()
    assert imu_from_hil_sensor(v, 1953, got) == IMU_REPEAT                  # the sample answered last
    v[5] = math.nan
    assert imu_from_hil_sensor(v, -1, got) == IMU_REFUSED
    q, p = np.array([0.6, 0.0, 0.8, 0.0]), np.array([1.0, -2.0, -0.5])
    m = np.zeros(layout(mavlink.MAVLink_att_pos_mocap_message).n_values)
    att_pos_mocap_values(7, q, p, m)
    q2, p2 = np.zeros(4), np.zeros(3)
    assert pose_from_att_pos_mocap(m, q2, p2) and q2.tolist() == q.tolist() and p2.tolist() == p.tolist()
    assert math.isnan(m[8]) and not m[9:].any()              # covariance unknown
    m[1] = 0.9                                               # |q| = 1.2: not a rotation
    assert not pose_from_att_pos_mocap(m, q2, p2)
    assert esc_rpm([100.0, 0.0, -5.0, 1e6]) == [955, 0, 0, 65535]


def test_the_output_kernel_frames_what_the_codec_would():
    w_src, u_act = np.array([300.0, 500.0, 700.0, 1200.0]), np.full(4, 200.0 ** 2)
    w_cmd, values, buf = np.zeros(4), np.zeros(19), np.zeros(300, dtype=np.uint8)
    n = rotor_command(w_src, False, 100.0, 1000.0, u_act, 0.5, 123456, True, True, w_cmd, values, buf, 9, 1, 1)
    controls = np.zeros(4)
    controls_from_speeds(w_src, 100.0, 1000.0, controls)
    assert controls.tolist() == values[2:6].tolist() and controls[3] == 1.0     # saturated at w_max
    assert np.allclose(u_act, 200.0 ** 2 + 0.5 * (w_src ** 2 - 200.0 ** 2))
    ref = Codec(1, 1)
    ref.seq = 9
    assert buf[:n].tobytes() == ref.encode_values(mavlink.MAVLink_hil_actuator_controls_message, 123456, 1,
                                                  *values[2:18].tolist(), mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    rotor_command(w_src, True, 100.0, 1000.0, u_act, 0.5, 0, False, False, w_cmd, values, buf, -1, 1, 1)
    assert w_cmd.tolist() == [100.0] * 4 and values[1] == 0.0 and values[-1] == 0      # idle, disarmed


@pytest.mark.parametrize("module", ["sitl.plant_process", "flightstack.process"])
def test_a_cpu_that_does_not_exist_is_a_one_line_error(module):
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", module, "run", "flight_nofault", "--cpu", "999", "--gcs", "none"]
                       if module == "flightstack.process" else
                       [sys.executable, "-m", module, "run", "flight_nofault", "--cpu", "999", "--bind", "127.0.0.1:0"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "--cpu" in r.stderr and "expected one of the CPUs" in r.stderr and "Traceback" not in r.stderr


def test_real_time_ticks_every_waiting_sample_up_to_the_catch_up_limit(tmp_path):
    from flightstack.plant_link import MAX_CATCH_UP
    from flightstack.process import FlightStack
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))                            # the plant: the link's peer
    fs = FlightStack("flight_nofault", None, None, tx.getsockname(), tmp_path, realtime=True)
    try:
        c = Codec(100, 1)
        pkts = []
        for k in range(MAX_CATCH_UP + 1):
            v = np.zeros(SENSOR.n_values)
            hil_sensor_values(k * 1953, np.array([0.0, 0, 0, 0, 0, -9.8]), v)
            pkts.append(c.encode_array(SENSOR, v))
        for pkt in pkts[:MAX_CATCH_UP]:                  # as many as may wait: a tick each, in order
            tx.sendto(pkt, fs.plant.address)
        loopback_barrier(tx)                              # every datagram sent is there
        groups = fs.plant.sample_groups(fs.plant.udp.receive())
        assert [int(g[-1].values[0]) for g in groups] == [k * 1953 for k in range(MAX_CATCH_UP)]
        for pkt in pkts:                                  # one more: only the newest is flown ...
            tx.sendto(pkt, fs.plant.address)
        loopback_barrier(tx)
        groups = fs.plant.sample_groups(fs.plant.udp.receive())
        assert len(groups) == 1 and len(groups[0]) == MAX_CATCH_UP + 1
        assert fs.plant.dispatch(groups[0], 0.0) and fs.plant.imu_time_us == MAX_CATCH_UP * 1953
        assert fs.plant.counts.samples_skipped == MAX_CATCH_UP         # ... and the older ones count as skipped
    finally:
        tx.close()
        fs.close()


def test_garbage_ends_a_datagram_and_hot_messages_in_mavlink_1_come_back_as_fields(link):
    a, tx, tlog = link
    truth, sensor = _datagram()
    v1 = mavlink.MAVLink(None, srcSystem=100, srcComponent=1)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    mav1 = mavlink.MAVLink_hil_sensor_message(7, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0, 0, 0, 1013.25, 0, 0, 20.0, 63, 0)
    mav1 = mav1.pack(v1, force_mavlink1=True)
    assert mav1[0] == 0xFE
    for data in (truth + b"\x00" + sensor, mav1):    # a junk byte ends the datagram; MAVLink 1
        tx.sendto(data, a.address)
        assert a.wait(1.0)
        msgs = a.receive()
    assert [type(m) for m in msgs] == [Fields] and msgs[0].get_type() == "HIL_SENSOR"
    assert msgs[0].values[0] == 7 and msgs[0].xgyro == 4.0 and msgs[0].xacc == 1.0
    assert a.stats.garbage == 1 and a.stats.as_dict()["by_type"] == {"HIL_STATE_QUATERNION": 1, "HIL_SENSOR": 1}
    assert [p for _, p in _read(tlog)] == [truth, mav1]      # the truth still only logged


@pytest.mark.parametrize("signed", [False, True])
def test_a_datagram_of_more_packets_than_one_scan_holds_is_read_whole(signed):
    key = bytes(range(32))
    a = MavUdp(None, None, 1, 1, accept_system=100, signing=Signing(key, 1) if signed else None,
               hot_types=("HIL_SENSOR",), log_only_types=("HIL_STATE_QUATERNION",))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        c = Codec(100, 1, Signing(key, 2) if signed else None)
        beat = [c.encode(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)) for _ in range(a.MAX_PACKETS + 44)]
        truth, sensor = _datagram(c)
        tx.sendto(b"".join(beat) + truth + sensor, a.address)
        assert a.wait(1.0)
        msgs = a.receive()
        assert len(msgs) == len(beat) + 1 and type(msgs[-1]) is Fields and msgs[-1].get_type() == "HIL_SENSOR"
        assert a.stats.refused() == 0 and a.stats.packets == len(beat) + 2
    finally:
        tx.close()
        a.close()


def test_the_launcher_watches_only_running_processes():
    import subprocess
    import sys
    from sitl.launcher import _ExitWatch
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    running = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    w = _ExitWatch(done, running)
    try:
        done.wait()
        w(0.01)
        assert list(w.fds) == ([running] if w.ok else [])   # the exited one no longer wakes the watch
    finally:
        running.kill()
        running.wait()
        w.close()


@pytest.mark.parametrize("case", ["forged signature", "another system", "a bad packet after it"])
def test_the_fast_lane_writes_nothing_into_the_callers_array_unless_the_datagram_is_accepted(case):
    """``receive_single`` copies a sample into the caller's value array only when its datagram
    is accepted whole on the fast lane: a HIL_SENSOR the scan unpacked but that is then refused
    (a signature that does not verify, a foreign system), or that comes in a datagram with a
    refused packet (then as a message of the general path), leaves the array as it was."""
    key = bytes(range(32))
    signed = case == "forged signature"
    a = MavUdp(None, None, 1, 1, accept_system=100, signing=Signing(key, 1) if signed else None,
               hot_types=("HIL_SENSOR",), log_only_types=("HIL_STATE_QUATERNION",))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    values = np.full(SENSOR.n_values, -7.0)
    try:
        if signed:
            truth, sensor = _datagram(Codec(100, 1, Signing(bytes(32), 2)))
        elif case == "another system":
            truth, sensor = _datagram(Codec(101, 1))
        else:
            truth, sensor = _datagram()
            sensor = sensor + b"\xfd\x01\x00\x00\x00\x64\x01\x00\x00\x00\x00\x00\x00"   # CRC wrong
        tx.sendto(truth + sensor, a.address)
        assert a.wait(1.0)
        got = a.receive_single(SENSOR, values)
        # refused, or (before the bad packet) returned as a message of the general path
        assert [m.get_type() for m in got] == (["HIL_SENSOR"] if case == "a bad packet after it" else [])
        assert (values == -7.0).all()
        assert a.stats.refused() == 1
    finally:
        tx.close()
        a.close()
