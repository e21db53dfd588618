"""The link's promises, in process (``tests/inprocess.py``): STATUSTEXT chunking, the cap on
datagrams read per pass, and non-finite values refused, counted and never acted on, on both ends
of the plant link."""
from __future__ import annotations

import math

import numpy as np
import pytest
from inprocess import TIMEOUT_S, InProcessVehicle, of_type, pack, udp_socket
from support import loopback_barrier

from flightstack.mavlink.protocol import layout
from flightstack.mavlink.protocol import mavlink as C
from flightstack.mavlink.udp import InputBudget, MavUdp
from flightstack.mavlink.messages import statustext_messages
from flightstack.mavlink.signing import Signing
from flightstack.process import FlightStack

SENSOR = layout(C.MAVLink_hil_sensor_message)
CONTROLS = layout(C.MAVLink_hil_actuator_controls_message)
ARMED = C.MAV_MODE_FLAG_SAFETY_ARMED
TEXT_LEN = 50                             # STATUSTEXT.text: char[50]


@pytest.fixture
def vehicle(tmp_path):
    """The ground-station vehicle (``flight_gcs``), its plant link and ground-station link on
    sockets of the test."""
    v = InProcessVehicle(tmp_path / "stack")
    yield v
    v.close()


# ---------------------------------------------------------------------------- STATUSTEXT
def _reassemble(msgs) -> list:
    """The texts a receiver makes of STATUSTEXT messages, as the MAVLink 2 definition says: id 0
    is a text on its own; chunks of one id in chunk_seq order, the text ending with the first
    chunk of fewer than 50 characters (a NUL in the field)."""
    out, parts = [], {}
    for m in msgs:
        if m.id == 0:
            out.append(m.text)
            continue
        seqs = parts.setdefault(m.id, [])
        assert m.chunk_seq == len(seqs), "chunks out of order or missing"
        seqs.append(m.text)
        if len(m.text) < TEXT_LEN:
            out.append("".join(seqs))
    return out


def _text(n: int, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    return "".join(chr(c) for c in rng.integers(ord("a"), ord("z") + 1, n))


@pytest.mark.parametrize("n, chunks", [(51, 2), (120, 3), (100, 3), (149, 3)])
def test_a_long_statustext_goes_out_in_mavlink2_chunks(vehicle, n, chunks):
    """A text of more than 50 characters: consecutive MAVLink 2 STATUSTEXTs with one id > 0 and
    chunk_seq 0, 1, 2, ..., every chunk but the last full (50 characters) and the last shorter
    (empty if the text is a multiple of 50), so a receiver reassembles exactly the text; on both
    links, with the severity given."""
    text = _text(n, seed=n)
    vehicle.fs.events.say(C.MAV_SEVERITY_WARNING, text, 0.0)
    for got in (vehicle.from_gcs_link(), vehicle.from_plant_link()):
        msgs = of_type(got, "STATUSTEXT")
        assert len(msgs) == chunks
        assert all(bytes(m.get_msgbuf())[0] == C.PROTOCOL_MARKER_V2 for m in msgs)
        assert len({m.id for m in msgs}) == 1 and msgs[0].id > 0
        assert [m.chunk_seq for m in msgs] == list(range(chunks))
        assert [len(m.text) for m in msgs[:-1]] == [TEXT_LEN] * (chunks - 1) and len(msgs[-1].text) < TEXT_LEN
        assert {m.severity for m in msgs} == {C.MAV_SEVERITY_WARNING}
        assert _reassemble(msgs) == [text]


@pytest.mark.parametrize("n", [1, 49, 50])
def test_a_statustext_of_at_most_50_characters_is_one_message(n):
    """Up to 50 characters: one STATUSTEXT, id 0 (no chunks), the whole text."""
    text = _text(n)
    msgs = statustext_messages(C.MAV_SEVERITY_INFO, text)
    assert len(msgs) == 1 and (msgs[0].id, msgs[0].chunk_seq) == (0, 0)
    pkt = msgs[0].pack(C.MAVLink(None))
    decoded = C.MAVLink(None).decode(bytearray(pkt))
    assert decoded.text == text


def test_two_long_texts_have_different_ids():
    """Chunks of two texts sent one after the other are told apart by their id."""
    a = statustext_messages(C.MAV_SEVERITY_INFO, _text(80, 1))
    b = statustext_messages(C.MAV_SEVERITY_INFO, _text(80, 2))
    assert a[0].id != b[0].id and a[0].id > 0 and b[0].id > 0


# ---------------------------------------------------------------------------- datagram cap
def test_a_receive_reads_at_most_its_cap_of_datagrams():
    """A flood cannot hold the loop: one receive() returns the messages of at most
    MAX_DATAGRAMS (64, README) datagrams; the others wait for the next call, none lost, in order.

    (Which datagrams have arrived when a call starts is up to the kernel, so the test checks
    what holds whatever the timing: no call above the cap, at least two calls for 100; once a
    barrier datagram has come through, all 100 are waiting and the first call takes exactly the
    cap.)"""
    assert MavUdp.MAX_DATAGRAMS == 64
    rx = MavUdp(None, None, 1, 1)
    tx = udp_socket()
    sender = C.MAVLink(None, srcSystem=2, srcComponent=1)
    n = 100
    try:
        for k in range(n):
            tx.sendto(pack(sender, C.MAVLink_named_value_int_message(k, b"K", k)), rx.address)
        loopback_barrier(tx)
        per_call, got = [], []
        while len(got) < n:
            assert rx.wait(TIMEOUT_S), f"only {len(got)} of {n} datagrams arrived"
            msgs = rx.receive()
            per_call.append(len(msgs))
            got += [m.value for m in msgs]
        assert got == list(range(n))
        assert per_call == [MavUdp.MAX_DATAGRAMS, n - MavUdp.MAX_DATAGRAMS], per_call
        assert rx.stats.datagrams == n
    finally:
        tx.close()
        rx.close()


@pytest.mark.parametrize("kind", ["garbage", "truncated", "wrong_address"])
def test_a_datagram_without_a_whole_packet_ends_a_call_whose_time_is_spent(kind):
    """The time budget is looked at after every datagram read, also one that held no whole packet
    (garbage, a truncated packet, a datagram from an address other than the peer): with a budget
    of 0 s a call reads one such datagram, stops on its budget (``budget_spent``), and the others
    wait for the next call."""
    tx, other = udp_socket(), udp_socket()
    sender = C.MAVLink(None, srcSystem=2, srcComponent=1)
    whole = pack(sender, C.MAVLink_named_value_int_message(0, b"K", 0))
    datagram = {"garbage": b"\x00" * 16384, "truncated": whole[:-3], "wrong_address": whole}[kind]
    rx = MavUdp(None, tx.getsockname() if kind != "wrong_address" else other.getsockname(), 1, 1,
                budget=InputBudget(max_packets=32, max_s=0.0))
    n = 5
    try:
        for _ in range(n):
            tx.sendto(datagram, rx.address)
        loopback_barrier(tx)
        assert rx.wait(TIMEOUT_S)
        for call in range(1, n + 1):
            assert rx.receive() == []
            assert (rx.stats.datagrams, rx.stats.budget_spent, getattr(rx.stats, kind)) == (call, call, call)
    finally:
        for s in (tx, other, rx):
            s.close()


class _HandlingClock:
    """A clock for the input budget that moves 0.1 ms for every ground-station message handled and
    never otherwise (reading takes no time on it)."""

    def __init__(self):
        self.tenths_ms = 0

    def __call__(self) -> float:
        return self.tenths_ms * 1e-4


@pytest.mark.parametrize("lockstep, per_tick", [(False, [10, 10, 10, 2, 1]), (True, [32, 1])])
def test_ground_station_handling_stops_on_the_ticks_time_budget_in_real_time_only(
        tmp_path, monkeypatch, lockstep, per_tick):
    """32 PINGs in one datagram, each taking 0.1 ms to handle (a clock of the test), with a budget
    of 0.95 ms (IN_GCS_S 0.00095): in real time a tick handles messages until its budget is spent (10
    a tick), the rest wait, in order, for the next ticks, which read nothing new until they are
    handled (a PING sent meanwhile is answered after them); the time metered (``input``) is the
    reading and the handling. In lockstep the budget counts packets only: all 32 in one tick."""
    v = InProcessVehicle(tmp_path / "stack")
    try:
        v.fs.plant.lockstep = lockstep
        (echo,) = of_type(v.set_param("IN_GCS_S", 0.00095), "PARAM_VALUE")
        assert echo.param_value == pytest.approx(0.00095)                 # accepted, not the old value
        station = v.gcs
        clock, handle = _HandlingClock(), station._handle

        def handle_taking_1_ms(m, t_s):
            handle(m, t_s)
            clock.tenths_ms += 1

        monkeypatch.setattr("flightstack.gcs.link._now", clock)
        monkeypatch.setattr("flightstack.mavlink.udp._now", clock)
        monkeypatch.setattr(station, "_handle", handle_taking_1_ms)
        meter0 = (station.link.stats.input.calls, station.link.stats.input.total_s)
        v.send(*[C.MAVLink_ping_message(0, seq, 0, 0) for seq in range(32)])
        v.gcs_sock.sendto(pack(v.me, C.MAVLink_ping_message(0, 100, 0, 0)), station.link.address)
        loopback_barrier(v.gcs_sock)
        answered = [[m.seq for m in of_type(v.from_gcs_link(), "PING")]]
        while len(answered) < len(per_tick):
            v.fs.gcs.tick(v.t_s)
            answered.append([m.seq for m in of_type(v.from_gcs_link(), "PING")])
        assert [len(a) for a in answered] == per_tick
        assert sum(answered, []) == list(range(32)) + [100]
        assert station.handling_deferred == (0 if lockstep else 3) and not station._unhandled
        meter = station.link.stats.input
        assert meter.calls - meter0[0] == len(per_tick)
        assert meter.total_s - meter0[1] == pytest.approx(0.0033)
        assert meter.max_s == pytest.approx(max(per_tick) * 1e-4)
    finally:
        v.close()


ANOTHER_HOST = ("192.0.2.9", 14550)        # TEST-NET-1 (RFC 5737): no datagram from 127.0.0.1 reaches it


def test_a_datagram_the_socket_refuses_to_send_is_counted():
    """An endpoint on the loopback with a peer on another host: the kernel refuses every send
    (no route from 127.0.0.1); each is counted (``send_errors``), none as sent, none raises."""
    link = MavUdp(("127.0.0.1", 0), ANOTHER_HOST, 1, 1)
    try:
        link.send(C.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3))
        assert not link.send_packets([link.codec.encode(C.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3))])
        link.resend()
        assert (link.stats.send_errors, link.stats.sent) == (3, 0)
    finally:
        link.close()


def test_gcs_bind_that_cannot_reach_the_ground_station_is_a_clear_error(tmp_path):
    """``--gcs-bind 127.0.0.1`` with a ground station on another host would send it nothing: the
    stack refuses to start, with one line naming the option and the ground station."""
    plant = udp_socket()
    try:
        with pytest.raises(ValueError, match=r"^--gcs-bind 127\.0\.0\.1: ground station 192\.0\.2\.9:14550: no route"):
            FlightStack("flight_gcs", None, None, plant.getsockname(), tmp_path, gcs=[ANOTHER_HOST],
                        gcs_bind="127.0.0.1")
    finally:
        plant.close()


# ---------------------------------------------------------------------------- non-finite values
def _controls(c1, armed=True, t_us=0):
    return C.MAVLink_hil_actuator_controls_message(t_us, [0.5, c1, 0.5, 0.5] + [0.0] * 12, ARMED if armed else 0, 1)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("lane", ["single", "general"])
def test_a_non_finite_rotor_command_is_refused_and_the_command_kept(plant_process, lane, bad):
    """HIL_ACTUATOR_CONTROLS with a control not finite, alone in its datagram (the lockstep fast
    lane) or after another message (the general path): refused, counted in ``rejected_values``,
    not taken as the answer, and the rotors keep the command in force; the next finite command
    is taken."""
    p = plant_process
    w0 = p.sim.w_cmd.copy()
    stack = C.MAVLink(None, srcSystem=1, srcComponent=1)
    extra = [] if lane == "single" else [C.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)]
    sock = udp_socket()
    try:
        for controls, answered in ((_controls(bad), False), (_controls(0.5), True)):
            sock.sendto(pack(stack, *extra, controls), p.link.address)
            assert p.link.wait(TIMEOUT_S)
            assert p._receive_answer(0) is answered
            if not answered:
                assert p.actuators.rejected_values == 1
                np.testing.assert_array_equal(p.sim.w_cmd, w0)
    finally:
        sock.close()
    assert p.actuators.rejected_values == 1
    w_mid = p.sim.plant.w_min + 0.5 * (p.sim.plant.w_max - p.sim.plant.w_min)
    np.testing.assert_allclose(p.sim.w_cmd, [w_mid] * 4, rtol=1e-7)
    assert not np.allclose(w0, w_mid)                       # the hover trim is not mid-range: a change


def test_a_disarmed_answer_idles_the_rotors_once_the_stack_has_flown(plant_process):
    """Disarmed answers before the stack's first armed one leave the plant's initial command (the
    hover trim of an airborne start); after an armed one, a disarmed answer (a forced disarm in
    flight) sends every rotor to idle, w_min, however the controls read."""
    p = plant_process
    trim = p.sim.w_cmd.copy()
    stack = C.MAVLink(None, srcSystem=1, srcComponent=1)
    sock = udp_socket()
    w_mid = p.sim.plant.w_min + 0.5 * (p.sim.plant.w_max - p.sim.plant.w_min)
    try:
        for controls, expected in ((_controls(0.5, armed=False), trim), (_controls(0.5), [w_mid] * 4),
                                   (_controls(0.5, armed=False), [p.sim.plant.w_min] * 4)):
            sock.sendto(pack(stack, controls), p.link.address)
            assert p.link.wait(TIMEOUT_S)
            assert p._receive_answer(0)
            np.testing.assert_allclose(p.sim.w_cmd, expected, rtol=1e-7)
    finally:
        sock.close()
    assert p.sim.plant.w_min < trim.min() and not np.allclose(trim, w_mid)


def _loop_input(fs):
    """What the stack's lockstep loop does with one datagram: the fast lane for a lone sample,
    else the general path. Returns (fast lane taken, a new IMU sample)."""
    plant = fs.plant
    msgs = plant.udp.receive_single(SENSOR, plant.sensor_in.values, log=False)
    return msgs is None, (plant.imu_sample(plant.sensor_in.values) if msgs is None else plant.dispatch(msgs, fs.loop.t_s))


def _sensor(t_us, gyro=(0.1, -0.2, 0.3), accel=(0.5, 0.0, -9.8)):
    return C.MAVLink_hil_sensor_message(t_us, *accel, *gyro, 0, 0, 0, 1013.25, 0, 0, 20.0, 0x3F, 0)


@pytest.mark.parametrize("field, bad", [(("gyro", 1), math.nan), (("accel", 2), math.nan), (("gyro", 0), math.inf)])
@pytest.mark.parametrize("lane", ["single", "general"])
def test_a_non_finite_imu_sample_is_refused_and_not_flown(vehicle, lane, field, bad):
    """HIL_SENSOR with a value not finite: refused and counted (``rejected_values``), no tick
    (not a new sample), the IMU values and the sample time unchanged; a finite sample next is
    flown."""
    fs = vehicle.fs
    imu0, t0 = fs.plant.sensor_in.imu.copy(), fs.plant.imu_time_us
    vec = {"gyro": [0.1, -0.2, 0.3], "accel": [0.5, 0.0, -9.8]}
    vec[field[0]][field[1]] = bad
    extra = [] if lane == "single" else [C.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)]
    vehicle.send_from_plant(pack(vehicle.sim, *extra, _sensor(1953, vec["gyro"], vec["accel"])))
    fast, got = _loop_input(fs)
    assert fast is (lane == "single")
    assert not got and fs.plant.counts.rejected_values == 1
    np.testing.assert_array_equal(fs.plant.sensor_in.imu, imu0)
    assert fs.plant.imu_time_us == t0
    vehicle.send_from_plant(pack(vehicle.sim, *extra, _sensor(1953)))
    fast, got = _loop_input(fs)
    assert got and fs.plant.counts.rejected_values == 1 and fs.plant.imu_time_us == 1953
    np.testing.assert_allclose(fs.plant.sensor_in.imu, [0.1, -0.2, 0.3, 0.5, 0.0, -9.8], rtol=1e-7)


def _mocap(t_us, q=(1.0, 0.0, 0.0, 0.0), p=(0.2, -0.1, -0.05)):
    cov = [math.nan] + [0.0] * 20                # as the plant sends it: covariance unknown
    return C.MAVLink_att_pos_mocap_message(t_us, list(q), *p, cov)


@pytest.mark.parametrize("q, p", [
    pytest.param((1.0, 0.0, 0.0, 0.0), (math.nan, -0.1, -0.05), id="x NaN"),
    pytest.param((1.0, 0.0, 0.0, 0.0), (0.2, -0.1, math.inf), id="z inf"),
    pytest.param((math.nan, 0.0, 0.0, 0.0), (0.2, -0.1, -0.05), id="q NaN"),
])
def test_a_non_finite_mocap_pose_is_refused_and_not_used(vehicle, q, p):
    """ATT_POS_MOCAP with a pose value not finite: refused and counted (``rejected_values``),
    never handed to the estimator: after the next tick there is still no position fix. The same
    pose made finite (covariance unknown, NaN, as the plant sends it) gives the fix."""
    fs = vehicle.fs
    dt_us = 1953
    vehicle.send_from_plant(pack(vehicle.sim, _mocap(0, q, p), _sensor(dt_us)))
    _, got = _loop_input(fs)
    assert got and fs.plant.counts.rejected_values == 1 and fs.plant.pending_mocap == []
    fs.loop.control_task(dt_us * 1e-6)
    assert fs.loop.estimation.last_mocap_t is None and not fs.loop.ins.initialised
    vehicle.send_from_plant(pack(vehicle.sim, _mocap(dt_us), _sensor(2 * dt_us)))
    _, got = _loop_input(fs)
    assert got and fs.plant.counts.rejected_values == 1 and len(fs.plant.pending_mocap) == 1
    fs.loop.control_task(2 * dt_us * 1e-6)
    assert fs.loop.estimation.last_mocap_t == pytest.approx(dt_us * 1e-6) and fs.loop.ins.initialised
    np.testing.assert_allclose(fs.loop.ins.p, [0.2, -0.1, -0.05], atol=1e-4)     # carried forward one tick


@pytest.mark.parametrize("signed", [False, True])
def test_the_plants_retry_of_an_answered_sample_is_answered_again_and_nothing_else(tmp_path, signed):
    """Lockstep: the plant's retry is a copy of the whole datagram (a mocap pose, ESC speeds and
    the sample), re-signed on a signed link. The stack answers it again with the same controls;
    the pose and the ESC sample are not taken a second time (a pose corrected twice would move
    the estimate, so the flight would depend on whether an answer was lost)."""
    key = bytes(range(32))
    plant = MavUdp(None, None, 100, C.MAV_COMP_ID_AUTOPILOT1, signing=Signing(key, 3) if signed else None)
    fs = FlightStack("flight_gcs", None, None, plant.address, tmp_path, signing_key=key if signed else None)
    try:
        plant.peer = fs.plant.address
        esc = C.MAVLink_esc_telemetry_1_to_4_message([0] * 4, [0] * 4, [0] * 4, [0] * 4, [5000] * 4, [0] * 4)
        plant.send(_sensor(1953))
        assert fs.plant.wait(TIMEOUT_S) and fs.plant.receive_lockstep(0.0)
        fs.loop.control_task(1953e-6)
        plant.send(_mocap(1953), esc, _sensor(3906))
        datagram = plant.last_datagram
        assert fs.plant.wait(TIMEOUT_S) and fs.plant.receive_lockstep(fs.loop.t_s)
        assert len(fs.plant.pending_mocap) == 1 and fs.plant.esc_time == 1953e-6
        fs.loop.control_task(3906e-6)                 # the tick: the pose taken, the answer sent
        assert fs.plant.pending_mocap == [] and fs.loop.estimation.last_mocap_t == pytest.approx(1953e-6)
        assert plant.wait(TIMEOUT_S)
        first = [m for m in plant.receive() if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        plant.resend(datagram)                        # the plant's retry: the answer was lost
        assert fs.plant.wait(TIMEOUT_S) and not fs.plant.receive_lockstep(fs.loop.t_s)
        assert fs.plant.counts.duplicate_samples == 1 and fs.plant.udp.stats.replay == 0
        assert fs.plant.pending_mocap == [] and fs.plant.esc_time == 1953e-6     # nothing taken again
        assert plant.wait(TIMEOUT_S)
        again = [m for m in plant.receive() if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        assert len(again) == 1 and again[0].get_payload() == first[-1].get_payload()
    finally:
        fs.close()
        plant.close()
