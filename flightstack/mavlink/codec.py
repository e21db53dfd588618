"""MAVLink 2 packets to and from pymavlink message objects, fast, with optional signing.

pymavlink defines every message (field order, wire types, ``CRC_EXTRA``); this module only
re-uses those definitions with a codec that does per packet what pymavlink's ``pack`` and
``decode`` do, minus their per-call set-up: a precomputed plan per message type, the header as
one ``struct`` call and the Python-level CRC of :mod:`flightstack.mavlink.protocol`. Packing and
decoding are byte-for-byte those of pymavlink (tested), about 3-5 times faster, which is what
lets the 512 Hz lockstep loop run well above real time. The hot lane (:meth:`Codec.encode_array`)
packs with the compiled kernels of :mod:`flightstack.mavlink.wire`.

With a :class:`~flightstack.mavlink.signing.Signing` state every sent packet is signed and every
received one must carry a valid, new signature (:mod:`flightstack.mavlink.signing`).
"""
from __future__ import annotations

import struct

import numpy as np

from flightstack.mavlink import wire
from flightstack.mavlink.protocol import (CRC, CRC_LEN, HEADER, HEADER_LEN, IFLAG_SIGNED, MAGIC_V2, MAX_PACKET_LEN,
                                          SIGNATURE_LEN, crc_bytes, mavlink)
from flightstack.mavlink.signing import Signing

__all__ = ["CodecError", "Codec", "RawPacket", "Fields"]

# bound once: a method of an imported name is looked up as an attribute (a new bound method)
# on every call
_pack_header, _pack_crc, _unpack_crc = HEADER.pack, CRC.pack, CRC.unpack_from


class CodecError(Exception):
    """A packet refused by :meth:`Codec.decode`; ``reason`` is one of ``"crc"``, ``"unknown_id"``,
    ``"garbage"``, ``"incompat_flags"`` (a flag other than signed: a framing this codec does not
    know, dropped as pymavlink drops it), ``"unsigned"``, ``"bad_signature"``, ``"replay"``."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


class RawPacket:
    """A checked packet (CRC, signature) that was not unpacked: only logged and counted."""

    __slots__ = ("_type", "_msgbuf")

    def __init__(self, msgname: str, pkt: bytes):
        self._type, self._msgbuf = msgname, pkt

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:
        return self._msgbuf[5]

    def get_msgbuf(self) -> bytes:
        return self._msgbuf


class Fields:
    """A checked packet of a hot-lane message (:mod:`flightstack.mavlink.wire`), unpacked into
    float64 ``values`` in wire order; ``layout.index`` names them (``m.values[m.layout.index["time_usec"]]``).
    Attribute access by field name also works (slow: for tests and rare use)."""

    __slots__ = ("layout", "values", "_msgbuf")

    def __init__(self, lay, values, pkt: bytes):
        self.layout, self.values, self._msgbuf = lay, values, pkt

    def get_type(self) -> str:
        return self.layout.name

    def get_srcSystem(self) -> int:
        return self._msgbuf[5]

    def get_msgbuf(self) -> bytes:
        return self._msgbuf

    def __getattr__(self, name):
        try:
            sl = self.layout.index[name]
        except KeyError:
            raise AttributeError(name) from None
        v = self.values[sl].tolist()
        return v[0] if sl.stop - sl.start == 1 and name not in self.layout.arrays else v


class _Plan:
    """Per message type: how its object maps to the wire, from pymavlink's class attributes."""

    __slots__ = ("cls", "msg_id", "crc_extra", "struct", "size", "encode_fields", "decode_fields",
                 "identity", "extra_byte", "names", "base", "plain")

    def __init__(self, cls):
        self.cls = cls
        self.msg_id = cls.id
        self.crc_extra = cls.crc_extra
        self.extra_byte = bytes((cls.crc_extra,))
        self.struct = cls.unpacker
        self.size = cls.unpacker.size
        # wire order: (attribute, array length or 0, is a char array)
        chars = {n for n, t in zip(cls.fieldnames, cls.fieldtypes) if t == "char"}
        self.encode_fields = []
        for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
            ch = name in chars
            self.encode_fields.append((f"_{name}_raw" if ch and n else name, 0 if ch else n))
        # constructor order: (start index in the unpacked tuple, array length or 0)
        starts, i = [], 0
        for n, ch in ((n, name in chars) for name, n in zip(cls.ordered_fieldnames, cls.array_lengths)):
            starts.append((i, 0 if ch else n))
            i += 1 if (ch or n == 0) else n
        self.decode_fields = [starts[o] for o in cls.orders]
        self.identity = all(n == 0 for _, n in starts) and list(cls.orders) == list(range(len(cls.orders))) \
            and not chars
        # without char fields the constructor only stores its arguments: a decoded object can be
        # built from the attributes a constructed one has (checked here, once per type)
        self.names = tuple(cls.fieldnames)
        self.plain = not chars
        if self.plain:
            proto = vars(cls(*(([0] * n) if n else 0 for _, n in self.decode_fields)))
            self.base = {k: v for k, v in proto.items() if k not in self.names and k not in _PER_PACKET}
            self.plain = set(proto) == set(self.base) | set(self.names) | _PER_PACKET


_PER_PACKET = {"_header", "_payload", "_msgbuf", "_crc", "_signed", "_link_id"}
_PLANS = {cls.id: _Plan(cls) for cls in mavlink.mavlink_map.values()}
_new = object.__new__
_Header = mavlink.MAVLink_header


class Codec:
    """Encoder and decoder for one endpoint (its ids, sequence numbers and signing).

    Parameters
    ----------
    system_id, component_id : int, this endpoint's ids in sent headers
    signing : Signing or None; with it, sent packets are signed and received ones must be
    """

    def __init__(self, system_id: int, component_id: int, signing: Signing | None = None):
        self.system_id, self.component_id = system_id, component_id
        self.signing = signing
        self.seq = 0
        self._buf = np.zeros(MAX_PACKET_LEN, dtype=np.uint8)            # encode_array's packet
        kernels = wire.kernels()
        self._encode_into, self._pack_payload = kernels["encode_into"], kernels["pack_payload"]

    def _finish(self, plan: _Plan, payload: bytes, seq: int, sign: bool) -> bytes:
        payload = payload.rstrip(b"\0") or b"\0"          # MAVLink 2 trailing-zero truncation
        mid = plan.msg_id
        header = _pack_header(MAGIC_V2, len(payload), IFLAG_SIGNED if sign else 0, 0, seq,
                              self.system_id, self.component_id, mid & 0xFFFF, mid >> 16)
        body = header + payload
        pkt = body + _pack_crc(crc_bytes(plan.extra_byte, crc_bytes(body[1:])))
        return self.signing.sign(pkt) if sign else pkt

    def _next_seq(self) -> int:
        s = self.seq
        self.seq = (s + 1) & 0xFF
        return s

    def kernel_sequence(self, n: int) -> int:
        """For a compiled kernel that frames ``n`` packets itself
        (:func:`flightstack.mavlink.wire.encode_into`): the first of ``n`` consecutive sequence
        numbers, or -1 on a signed link, where the kernel only fills the values and the caller
        packs and signs them with :meth:`encode_array`."""
        if self.signing is not None:
            return -1
        s = self.seq
        self.seq = (s + n) & 0xFF
        return s

    def encode(self, msg, sequence: bool = True) -> bytes:
        """The packet of a pymavlink message object. ``sequence=False``: a separate sequence of 0
        for packets that are only logged, never sent, so the link's own sequence stays gap-free."""
        plan = _PLANS[type(msg).id]
        vals = []
        for name, n in plan.encode_fields:
            v = getattr(msg, name)
            if n:
                vals.extend(v)
            else:
                vals.append(v)
        return self._finish(plan, plan.struct.pack(*vals), self._next_seq() if sequence else 0,
                            self.signing is not None)

    def encode_values(self, cls, *values, sequence: bool = True) -> bytes:
        """The packet of message class ``cls`` from its field values in wire order (arrays
        flattened; what pymavlink's generated ``pack`` passes to ``struct``): no message object."""
        plan = _PLANS[cls.id]
        return self._finish(plan, plan.struct.pack(*values), self._next_seq() if sequence else 0,
                            self.signing is not None)

    def encode_array(self, lay, values, sequence: bool = True) -> bytes:
        """The packet of ``lay``'s message (a :class:`flightstack.mavlink.protocol.Layout`) from
        float64 ``values`` in wire order, packed by the compiled kernels: the hot lane, byte for
        byte what :meth:`encode_values` gives for the same values."""
        seq = self._next_seq() if sequence else 0
        buf = self._buf
        if self.signing is None:
            end = self._encode_into(buf, lay.table, values, lay.size, seq, self.system_id, self.component_id,
                                    lay.msg_id, lay.crc_extra)
            return buf[:end].tobytes()
        self._pack_payload(buf, HEADER_LEN, lay.table, values)
        return self._finish(_PLANS[lay.msg_id], buf[HEADER_LEN:HEADER_LEN + lay.size].tobytes(), seq, True)

    def resign(self, datagram: bytes) -> bytes:
        """``datagram`` (packets of this codec) with every signed packet signed again with a fresh
        timestamp (:meth:`~flightstack.mavlink.signing.Signing.resign`): a retry the receiver
        takes as new, not as a replay. Unsigned packets are kept as they are."""
        out, i, n = [], 0, len(datagram)
        while i + HEADER_LEN <= n and datagram[i] == MAGIC_V2:
            signed = datagram[i + 2] & IFLAG_SIGNED
            end = i + HEADER_LEN + datagram[i + 1] + CRC_LEN + (SIGNATURE_LEN if signed else 0)
            pkt = datagram[i:end]
            out.append(self.signing.resign(pkt) if signed and self.signing is not None else pkt)
            i = end
        return b"".join(out) + datagram[i:]

    def signature_refusal(self, pkt: bytes) -> str:
        """With signing on: '' if ``pkt`` (CRC already checked) is signed, genuine and new, else
        the refusal reason ("unsigned", "bad_signature", "replay"). Without signing: ''."""
        if self.signing is None:
            return ""
        if not pkt[2] & IFLAG_SIGNED:
            return "unsigned"
        return self.signing.check(pkt, pkt[5], pkt[6])

    def decode(self, pkt: bytes, unpack_ids=None):
        """A pymavlink message object from one whole MAVLink 2 packet; raises :class:`CodecError`.

        ``unpack_ids``: a set of message ids; a checked packet of another id comes back as a
        :class:`RawPacket` (a receiver that only logs a message need not unpack it). None: all.
        """
        mlen, iflags = pkt[1], pkt[2]
        if iflags & ~IFLAG_SIGNED:
            raise CodecError("incompat_flags", f"0x{iflags:02x}")
        signed = iflags & IFLAG_SIGNED
        end = HEADER_LEN + mlen
        if len(pkt) != end + CRC_LEN + (SIGNATURE_LEN if signed else 0):
            raise CodecError("garbage", "length does not match the header")
        mid = pkt[7] | (pkt[8] << 8) | (pkt[9] << 16)
        plan = _PLANS.get(mid)
        if plan is None:
            raise CodecError("unknown_id", str(mid))
        if crc_bytes(plan.extra_byte, crc_bytes(pkt[1:end])) != _unpack_crc(pkt, end)[0]:
            raise CodecError("crc", f"message id {mid}")
        why = self.signature_refusal(pkt)
        if why:
            raise CodecError(why, f"message id {mid}")
        if unpack_ids is not None and mid not in unpack_ids:
            return RawPacket(plan.cls.msgname, pkt)
        payload = pkt[HEADER_LEN:end]
        if mlen < plan.size:
            payload = payload + bytes(plan.size - mlen)
        try:
            t = plan.struct.unpack_from(payload)
        except struct.error as exc:
            raise CodecError("garbage", str(exc)) from None
        if plan.identity:
            args = t
        else:
            args = [t[i] if n == 0 else list(t[i:i + n]) for i, n in plan.decode_fields]
        h = _new(_Header)
        h.__dict__.update(msgId=mid, mlen=mlen, incompat_flags=iflags, compat_flags=pkt[3], seq=pkt[4],
                          srcSystem=pkt[5], srcComponent=pkt[6])
        if plan.plain:
            m = _new(plan.cls)
            d = m.__dict__
            d.update(plan.base)
            d.update(zip(plan.names, args))
        else:
            args = [a.rstrip(b"\0") if isinstance(a, bytes) else a for a in args]
            try:
                m = plan.cls(*args)
            except Exception as exc:              # e.g. a char field that is not ASCII
                raise CodecError("garbage", str(exc)) from None
            d = m.__dict__
        d["_header"] = h
        d["_msgbuf"] = pkt
        d["_payload"] = pkt[HEADER_LEN:end]
        d["_crc"] = _unpack_crc(pkt, end)[0]
        d["_signed"] = bool(signed)
        d["_link_id"] = pkt[-13] if signed else None
        return m
