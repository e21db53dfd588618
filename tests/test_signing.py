"""MAVLink 2 signing against what others do: a new stream whose first timestamp is more than a
minute behind the receiver's clock is a replay (the MAVLink signing specification), and a
passphrase key file gives the key MAVProxy's ``signing setup PASSPHRASE`` gives.

The senders here are pymavlink's own signing code, the receiver is this project's codec with its
clock fixed, so no test depends on the wall clock."""
from __future__ import annotations

import hashlib

import pytest
from inprocess import TIMEOUT_S, pack, udp_socket

from flightstack.mavlink.codec import Codec, CodecError
from flightstack.mavlink.signing import Signing, load_signing_key
from flightstack.mavlink.udp import MavUdp, mavlink as C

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
