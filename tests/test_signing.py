"""MAVLink 2 signing against what others do: a new stream whose first timestamp is more than a
minute behind the receiver's clock is a replay (the MAVLink signing specification), and a
passphrase key file gives the key MAVProxy's ``signing setup PASSPHRASE`` gives.

The senders here are pymavlink's own signing code, the receiver is this project's codec with its
clock fixed, so no test depends on the wall clock."""
from __future__ import annotations

import hashlib
import subprocess
import sys

import pytest
from inprocess import TIMEOUT_S, pack, udp_socket

from flightstack.mavlink.codec import Codec, CodecError
from flightstack.mavlink.signing import Signing, load_signing_key
from flightstack.mavlink.protocol import mavlink as C
from flightstack.mavlink.udp import MavUdp
from flightstack.process import FlightStack

KEY = bytes(range(32))
NOW = 3_200_000_000_000        # the receiver's clock: 10 us units since 2015-01-01 (early 2025)
MINUTE = 6_000_000             # one minute in signing-timestamp units


def _signer(key: bytes, timestamp: int, link_id: int = 3):
    """A pymavlink sender that signs with ``key``, its first timestamp ``timestamp``."""
    mav = C.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.link_id, mav.signing.timestamp = link_id, timestamp
    return mav


def _clock(started: int = NOW - 10 * MINUTE):
    """A receiver's clock (signing-timestamp units) that reads ``started`` once (the
    endpoint's start), then :data:`NOW`."""
    reads = iter([started])
    return lambda: next(reads, NOW)


def _receiver(monkeypatch, key: bytes = KEY) -> Codec:
    return Codec(1, 1, Signing(key, link_id=1, clock=_clock()))


HEARTBEAT = C.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


@pytest.mark.parametrize("age, refused", [
    (0, False),
    (MINUTE - 100, False),               # 59.999 s behind: a new stream may start so
    (MINUTE + 100, True),                # 60.001 s behind: a replay
    (100 * MINUTE, True),
    (-MINUTE, False),                    # ahead of the receiver's clock: accepted
])
def test_a_new_stream_more_than_a_minute_old_is_a_replay(monkeypatch, age, refused):
    """The first packet of a new (link id, system, component) stream is accepted only if its
    timestamp is at most a minute behind the receiver's clock."""
    rx = _receiver(monkeypatch)
    pkt = pack(_signer(KEY, NOW - age), HEARTBEAT)
    assert int.from_bytes(pkt[-12:-6], "little") == NOW - age         # the stamp pymavlink sent
    if refused:
        with pytest.raises(CodecError) as e:
            rx.decode(pkt)
        assert e.value.reason == "replay"
    else:
        assert rx.decode(pkt).get_type() == "HEARTBEAT"


def test_an_old_stream_start_is_counted_and_does_not_open_the_stream(monkeypatch):
    """On an endpoint: the stale first packet is counted as ``replay`` and returns nothing; it
    does not open the stream, so the sender's packets stay refused until they are fresh, and a
    fresh one is accepted."""
    rx = MavUdp(None, None, 1, 1, signing=Signing(KEY, link_id=1, clock=_clock()))
    tx = udp_socket()
    stale, fresh = _signer(KEY, NOW - 2 * MINUTE), _signer(KEY, NOW)
    try:
        for mav, n in ((stale, 0), (stale, 0), (fresh, 1)):
            tx.sendto(pack(mav, HEARTBEAT), rx.address)
            assert rx.wait(TIMEOUT_S)
            assert len(rx.receive()) == n
        assert rx.stats.replay == 2 and rx.stats.packets == 1 and rx.stats.bad_signature == 0
    finally:
        tx.close()
        rx.close()


def _mavproxy_key(passphrase: str) -> bytes:
    """What MAVProxy's ``signing setup PASSPHRASE`` sets (MAVProxy 1.8.74,
    ``MAVProxy/modules/mavproxy_signing.py``, ``SigningModule.passphrase_to_key``), reproduced."""
    h = hashlib.new('sha256')
    passphrase = passphrase.encode('ascii')
    h.update(passphrase)
    return h.digest()


PASSPHRASES = [
    pytest.param("swordfish", "swordfish\n", id="a line as echo writes it"),
    pytest.param("swordfish", "swordfish", id="no newline"),
    pytest.param("swordfish", "swordfish\r\n", id="CRLF"),
    pytest.param("g" * 64, "g" * 64 + "\n", id="64 characters, not hex"),
    pytest.param("Tr0ub4dor&3", "Tr0ub4dor&3\n", id="punctuation"),
]


@pytest.mark.parametrize("passphrase, file_text", PASSPHRASES)
def test_a_passphrase_key_file_gives_mavproxys_key(tmp_path, passphrase, file_text):
    """A key file holding a passphrase (not 64 hex characters) gives the 32-byte key MAVProxy
    derives from the same passphrase, so a MAVProxy session set up with it talks to the vehicle."""
    path = tmp_path / "link.key"
    path.write_bytes(file_text.encode("ascii"))
    assert load_signing_key(path) == _mavproxy_key(passphrase)


def test_mavproxys_own_passphrase_hash_agrees(tmp_path):
    """The same against the MAVProxy installed (a test dependency): its own function."""
    mod = pytest.importorskip("MAVProxy.modules.mavproxy_signing")
    path = tmp_path / "link.key"
    path.write_text("swordfish\n")
    assert load_signing_key(path) == mod.SigningModule.passphrase_to_key(None, "swordfish")


def test_a_packet_signed_by_a_mavproxy_key_is_accepted(tmp_path, monkeypatch):
    """pymavlink signing with MAVProxy's key of the passphrase (what MAVProxy sends after
    ``signing setup swordfish``) is accepted by an endpoint keyed from the passphrase file;
    one keyed from another passphrase refuses it as a bad signature."""
    path = tmp_path / "link.key"
    path.write_text("swordfish\n")
    pkt = pack(_signer(_mavproxy_key("swordfish"), NOW), HEARTBEAT)
    assert _receiver(monkeypatch, load_signing_key(path)).decode(pkt).get_type() == "HEARTBEAT"
    path.write_text("swordfish2\n")
    with pytest.raises(CodecError) as e:
        _receiver(monkeypatch, load_signing_key(path)).decode(pkt)
    assert e.value.reason == "bad_signature"


@pytest.mark.parametrize("content, complaint", [
    pytest.param(b"", "empty", id="empty"),
    pytest.param(b"\n", "empty", id="a newline only"),
    pytest.param(b"0x" + KEY.hex().encode(), "another notation", id="0x prefix"),
    pytest.param(":".join(f"{b:02x}" for b in KEY).encode(), "another notation", id="colons"),
    pytest.param(KEY.hex().encode() + b"  # the vehicle", "'#'", id="a comment"),
    pytest.param(KEY.hex()[:62].encode(), "62 hex digits", id="62 digits"),
    pytest.param(b"deadbeef", "8 hex digits", id="a short hex text"),
    pytest.param(KEY.hex().encode() + b"\n" + KEY.hex().encode(), "more than one line", id="two lines"),
    pytest.param(b" swordfish", "spaces at the start or end", id="a leading space"),
    pytest.param("sw\u00f6rdfish".encode(), "not ASCII", id="not ASCII"),
    pytest.param(b"sword\tfish", "control character", id="a tab"),
])
def test_a_key_file_in_another_format_is_refused_naming_the_file_and_the_format(tmp_path, content, complaint):
    """Anything but one line of 64 hex digits or a passphrase that is not only hex digits is
    refused with the file, what is wrong and the format expected: ambiguous content never
    silently becomes a passphrase."""
    path = tmp_path / "link.key"
    path.write_bytes(content)
    path.chmod(0o600)
    with pytest.raises(ValueError) as e:
        load_signing_key(path, warn=pytest.fail)
    text = str(e.value)
    assert str(path) in text and complaint in text and "64 hexadecimal digits" in text
    assert KEY.hex() not in text                                   # the key is never printed


def test_a_key_file_others_may_read_is_taken_with_a_warning(tmp_path):
    path = tmp_path / "link.key"
    path.write_text(KEY.hex() + "\n")
    warnings = []
    path.chmod(0o600)
    assert load_signing_key(path, warn=warnings.append) == KEY and warnings == []
    path.chmod(0o644)
    assert load_signing_key(path, warn=warnings.append) == KEY
    assert len(warnings) == 1 and str(path) in warnings[0] and "0644" in warnings[0] and "chmod 600" in warnings[0]


def test_a_sequence_recorded_before_a_restart_is_refused_after_it():
    """A receiver restarted (a new :class:`Signing`, its streams forgotten) refuses every packet
    stamped before it started, even less than a minute old; the restarted sender's stamps, from
    the wall clock, are newer than any its predecessor sent."""
    clock = [NOW]
    sender = Codec(255, 190, Signing(KEY, 3, clock=lambda: clock[0]))
    receiver = Codec(1, 1, Signing(KEY, 1, clock=lambda: clock[0] - MINUTE))
    recorded = [sender.encode(HEARTBEAT) for _ in range(40)]
    assert all(receiver.decode(p).get_type() == "HEARTBEAT" for p in recorded)
    clock[0] += 100_000                                            # 1 s later: both restart
    restarted = Codec(1, 1, Signing(KEY, 1, clock=lambda: clock[0]))
    refused = 0
    for p in recorded:
        with pytest.raises(CodecError) as e:
            restarted.decode(p)
        refused += e.value.reason == "replay"
    assert refused == 40
    new_sender = Codec(255, 190, Signing(KEY, 3, clock=lambda: clock[0]))
    fresh = new_sender.encode(HEARTBEAT)
    stamp = int.from_bytes(fresh[-12:-6], "little")
    assert stamp > max(int.from_bytes(p[-12:-6], "little") for p in recorded)
    assert restarted.decode(fresh).get_type() == "HEARTBEAT"


def test_the_send_timestamp_never_goes_back_and_a_clock_before_2015_is_refused():
    clock = [NOW]
    s = Signing(KEY, 1, clock=lambda: clock[0])
    stamps = []
    for step in (0, 0, -5 * MINUTE, 10, 0):                      # the wall clock set back
        clock[0] += step
        stamps.append(int.from_bytes(s.sign(bytes(12))[-12:-6], "little"))
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    with pytest.raises(ValueError, match="before 2015"):
        Signing(KEY, 1, clock=lambda: 0)


@pytest.mark.parametrize("signed", [False, True])
def test_a_packet_with_an_unknown_incompatibility_flag_is_refused(signed):
    """A MAVLink 2 header with an incompat flag other than signed (0x01) is a framing nobody
    here knows: refused (``incompat_flags``) by the codec and by an endpoint, as pymavlink
    drops it, and the rest of the datagram with it."""
    tx = Codec(255, 190, Signing(KEY, 3, clock=lambda: NOW) if signed else None)
    good = tx.encode(HEARTBEAT)
    bad = bytearray(tx.encode(HEARTBEAT))
    bad[2] |= 0x02
    bad = bytes(bad)
    rx = Codec(1, 1, Signing(KEY, 1, clock=_clock()) if signed else None)
    with pytest.raises(CodecError) as e:
        rx.decode(bad)
    assert e.value.reason == "incompat_flags"
    theirs = C.MAVLink(None)
    theirs.robust_parsing = True
    assert [m.get_type() for m in theirs.parse_buffer(bad) or []] in ([], ["BAD_DATA"])
    ep = MavUdp(None, None, 1, 1, signing=Signing(KEY, 1, clock=_clock()) if signed else None)
    sock = udp_socket()
    try:
        sock.sendto(bad + good, ep.address)
        assert ep.wait(TIMEOUT_S)
        assert ep.receive() == []
        assert ep.stats.incompat_flags == 1 and ep.stats.packets == 0
        sock.sendto(good, ep.address)
        assert ep.wait(TIMEOUT_S) and [m.get_type() for m in ep.receive()] == ["HEARTBEAT"]
    finally:
        sock.close()
        ep.close()


def _accepted_each(link, sock, packets) -> list:
    """How many messages ``link`` (a MavUdp) accepts of each of ``packets``, sent from ``sock``
    one datagram each."""
    counts = []
    for pkt in packets:
        sock.sendto(pkt, link.address)
        assert link.wait(TIMEOUT_S)
        counts.append(len(link.receive()))
    return counts


@pytest.mark.parametrize("signed", [False, True])
def test_a_packet_with_the_endpoints_own_ids_is_refused_as_a_reflection(signed):
    """A packet carrying this endpoint's own system and component id (its own packets sent back,
    or the vehicle's other link looped onto this one) is refused (``reflected``), signed with the
    right key or not; the same from another component is accepted."""
    key_of = (lambda: Signing(KEY, 2, clock=lambda: NOW)) if signed else (lambda: None)
    ep = MavUdp(None, None, 1, 1, signing=Signing(KEY, 1, clock=_clock()) if signed else None)
    sock = udp_socket()
    try:
        assert _accepted_each(ep, sock, [Codec(1, c, key_of()).encode(HEARTBEAT) for c in (1, 2)]) == [0, 1]
        assert ep.stats.reflected == 1 and ep.stats.packets == 1
    finally:
        sock.close()
        ep.close()


def test_each_link_may_have_its_own_key(tmp_path):
    """``signing_key`` keys the plant link, ``gcs_signing_key`` the ground-station link: a packet
    signed with the other link's key is refused as a bad signature on each (so the stack's own
    ground-station traffic can never pass for the plant's), its own link's key is accepted."""
    plant_key, gcs_key = KEY, bytes(range(50, 82))
    plant, gcs = udp_socket(), udp_socket()
    fs = FlightStack("flight_gcs", None, None, plant.getsockname(), tmp_path, gcs=[gcs.getsockname()],
                     signing_key=plant_key, gcs_signing_key=gcs_key)
    try:
        for link, sock, own, other in ((fs.gcs.stations[0].link, gcs, gcs_key, plant_key),
                                       (fs.plant.udp, plant, plant_key, gcs_key)):
            packets = [Codec(100, 1, Signing(key, 4)).encode(HEARTBEAT) for key in (other, own)]
            assert _accepted_each(link, sock, packets) == [0, 1]
            assert link.stats.bad_signature == 1 and link.stats.packets == 1
    finally:
        fs.close()
        plant.close()
        gcs.close()


def test_a_signed_packet_taken_on_one_ground_station_link_is_a_replay_on_the_other(tmp_path):
    """The ground-station links of a vehicle share one replay history (as ArduPilot shares its
    signing across channels): a signed command captured on station A's link and sent to station
    B's link, from B's own peer address, is refused there as a replay and not obeyed; a fresh
    packet of the same stream is accepted on B."""
    plant, a, b = udp_socket(), udp_socket(), udp_socket()
    fs = FlightStack("flight_gcs", None, None, plant.getsockname(), tmp_path,
                     gcs=[a.getsockname(), b.getsockname()], gcs_signing_key=KEY)
    try:
        station_a, station_b = fs.gcs.stations
        gcs = Codec(255, 190, Signing(KEY, link_id=0))
        command = C.MAVLink_command_long_message(1, 1, C.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                 C.MAVLINK_MSG_ID_ATTITUDE, 1e6, 0, 0, 0, 0, 0)
        captured = gcs.encode(command)
        assert _accepted_each(station_a.link, a, [captured]) == [1]
        assert _accepted_each(station_b.link, b, [captured, gcs.encode(command)]) == [0, 1]
        assert station_b.link.stats.replay == 1 and station_b.link.stats.packets == 1
    finally:
        fs.close()
        for sock in (plant, a, b):
            sock.close()


@pytest.mark.parametrize("flag", ["--signing-key", "--gcs-signing-key"])
def test_a_bad_key_file_stops_the_stack_with_one_line_naming_it(tmp_path, flag):
    key = tmp_path / "link.key"
    key.write_text("0x" + KEY.hex() + "\n")
    r = subprocess.run([sys.executable, "-m", "flightstack.process", "run", "flight_gcs", "--gcs", "127.0.0.1:9",
                        "--log", str(tmp_path / "log"), flag, str(key)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert str(key) in r.stderr and "another notation" in r.stderr and KEY.hex() not in r.stderr + r.stdout
