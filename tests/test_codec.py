"""The MAVLink codec against pymavlink: the same bytes for every message, the same objects back,
and MAVLink 2 signing (genuine packets accepted, forged, unsigned and replayed ones refused)."""
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flightstack.mavlink.codec import Codec, CodecError, RawPacket
from flightstack.mavlink.signing import Signing, load_signing_key
from support import random_message

ALL_TYPES = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.msgname)
def test_same_bytes_and_fields_as_pymavlink(cls):
    rng = random.Random(cls.id)
    mav = mavlink.MAVLink(None, srcSystem=7, srcComponent=3)
    codec = Codec(7, 3)
    for seq in range(3):
        m = random_message(cls, rng)
        ref = m.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        assert codec.encode(m) == ref
        a, b = mav.decode(bytearray(ref)), codec.decode(ref)
        assert b.to_dict() == a.to_dict()
        assert (b.get_srcSystem(), b.get_srcComponent(), b.get_seq(), b.get_crc(), bytes(b.get_msgbuf())) == \
            (a.get_srcSystem(), a.get_srcComponent(), a.get_seq(), a.get_crc(), bytes(a.get_msgbuf()))


def test_encode_values_equals_encode_of_the_object():
    c1, c2 = Codec(1, 1), Codec(1, 1)
    m = mavlink.MAVLink_hil_actuator_controls_message(123, [0.25] * 4 + [0.0] * 12, 128, 1)
    assert c1.encode_values(type(m), 123, 1, *m.controls, 128) == c2.encode(m)


def test_refusals_name_the_reason():
    c = Codec(1, 1)
    pkt = bytearray(c.encode(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)))
    pkt[-1] ^= 0xFF
    with pytest.raises(CodecError) as e:
        c.decode(bytes(pkt))
    assert e.value.reason == "crc"
    unknown = bytearray(pkt)
    unknown[7:10] = (250, 250, 0)               # id 64250: not in the dialect
    with pytest.raises(CodecError) as e:
        c.decode(bytes(unknown))
    assert e.value.reason == "unknown_id"
    with pytest.raises(CodecError) as e:
        c.decode(bytes(pkt[:-3]))
    assert e.value.reason == "garbage"


def test_log_only_packets_are_checked_but_not_unpacked():
    c = Codec(1, 1)
    pkt = c.encode(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3))
    r = c.decode(pkt, unpack_ids=set())
    assert isinstance(r, RawPacket) and r.get_type() == "HEARTBEAT" and r.get_msgbuf() == pkt
    bad = pkt[:-1] + bytes([pkt[-1] ^ 1])
    with pytest.raises(CodecError):
        c.decode(bad, unpack_ids=set())


KEY = bytes(range(32))


def test_signed_packets_verify_with_pymavlink_and_back():
    tx = Codec(1, 1, Signing(KEY, link_id=4))
    pkt = tx.encode(mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3))
    assert pkt[2] & mavlink.MAVLINK_IFLAG_SIGNED and len(pkt) == 12 + pkt[1] + 13
    mav = mavlink.MAVLink(None)
    mav.signing.secret_key = KEY
    assert mav.decode(bytearray(pkt)).get_signed()          # pymavlink accepts our signature
    mav.signing.sign_outgoing, mav.signing.link_id, mav.srcSystem = True, 9, 255
    rx = Codec(1, 1, Signing(KEY))
    mav.signing.timestamp = rx.signing.started + 1           # a stream that starts after the receiver
    theirs = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
    assert rx.decode(theirs).get_type() == "HEARTBEAT"       # and we accept pymavlink's


def test_unsigned_forged_and_replayed_packets_are_refused():
    tx = Codec(255, 190, Signing(KEY))
    rx = Codec(1, 1, Signing(KEY))
    cmd = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    first = tx.encode(cmd)
    assert rx.decode(first).command == 400
    with pytest.raises(CodecError) as e:
        rx.decode(first)                                   # the same packet again: a replay
    assert e.value.reason == "replay"
    with pytest.raises(CodecError) as e:
        rx.decode(Codec(255, 190).encode(cmd))             # no signature
    assert e.value.reason == "unsigned"
    forged = Codec(255, 190, Signing(bytes(32))).encode(cmd)   # another key
    with pytest.raises(CodecError) as e:
        rx.decode(forged)
    assert e.value.reason == "bad_signature"
    assert rx.decode(tx.encode(cmd)).command == 400      # a new genuine packet still passes


def test_a_forged_packet_does_not_advance_the_stream_timestamp():
    tx = Codec(255, 190, Signing(KEY))
    rx = Codec(1, 1, Signing(KEY))
    genuine = tx.encode(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    future = bytearray(genuine)
    future[-12:-6] = (2 ** 47).to_bytes(6, "little")         # far-future stamp, signature now wrong
    with pytest.raises(CodecError):
        rx.decode(bytes(future))
    assert rx.decode(genuine).get_type() == "HEARTBEAT"


def test_key_file_forms_and_errors(tmp_path):
    hexfile = tmp_path / "k.hex"
    hexfile.write_text(KEY.hex() + "\n")
    assert load_signing_key(hexfile) == KEY
    phrase = tmp_path / "k.txt"
    phrase.write_text("correct horse\n")
    assert len(load_signing_key(phrase)) == 32 and load_signing_key(phrase) != KEY
    with pytest.raises(ValueError, match="k.missing"):
        load_signing_key(tmp_path / "k.missing")
    (tmp_path / "empty").write_text("")
    with pytest.raises(ValueError, match="empty"):
        load_signing_key(tmp_path / "empty")
    assert KEY.hex() not in repr(Signing(KEY)) and "hidden" in repr(Signing(KEY))
