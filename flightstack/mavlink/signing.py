"""MAVLink 2 signing (``../shared/reference/mavlink.md``): the key, and the signing state of one
endpoint.

With a :class:`Signing` key every sent packet carries the 13-byte signature block (link id,
48-bit timestamp in 10 us units since 2015-01-01, first 6 bytes of SHA-256(key + packet));
received packets must carry a valid one, and a timestamp not newer than the last one of the same
stream (link id, system, component) is a replay and refused. The signature is checked before the
stream's timestamp is updated, so a forged packet cannot advance it. The codec
(:mod:`flightstack.mavlink.codec`) signs and checks with it.
"""
from __future__ import annotations

import hashlib
import os
import time

__all__ = ["Signing", "load_signing_key"]

_SIGN_EPOCH_UNIX_S = 1420070400          # 2015-01-01 00:00:00 UTC
_NEW_STREAM_LAG = 6_000_000              # one minute in timestamp units (10 us)


def load_signing_key(path) -> bytes:
    """The 32-byte secret key in ``path``: 64 hexadecimal characters (the usual key file), or any
    other text, hashed with SHA-256 as MAVProxy's ``signing setup PASSPHRASE`` does.

    Raises ValueError naming the file if it cannot be read or is empty. The key is never printed.
    """
    try:
        text = open(os.fspath(path), "rb").read().strip()
    except OSError as exc:
        raise ValueError(f"signing key file {path}: {exc.strerror}") from None
    if not text:
        raise ValueError(f"signing key file {path}: empty (expected 64 hex characters or a passphrase)")
    try:
        if len(text) == 64:
            return bytes.fromhex(text.decode("ascii"))
    except (ValueError, UnicodeDecodeError):
        pass
    return hashlib.sha256(text).digest()


class Signing:
    """MAVLink 2 signing state of one endpoint.

    Parameters
    ----------
    key : bytes, 32-byte secret key (see :func:`load_signing_key`)
    link_id : int, 0..255, this endpoint's link id in the signature block
    """

    def __init__(self, key: bytes, link_id: int = 0):
        if len(key) != 32:
            raise ValueError("signing key: expected 32 bytes")
        self._key = key
        self.link_id = link_id
        self.timestamp = 0                # last timestamp sent, 10 us units since 2015-01-01
        self.streams: dict = {}           # (link id, system, component) -> last timestamp accepted

    def __repr__(self) -> str:             # the key never appears in a log or a traceback
        return f"Signing(link_id={self.link_id}, key=<hidden>)"

    def _now(self) -> int:
        return int((time.time() - _SIGN_EPOCH_UNIX_S) * 1e5)

    def sign(self, packet: bytes) -> bytes:
        """``packet`` (header with the signed flag set, payload, CRC) with its signature block."""
        self.timestamp = max(self.timestamp + 1, self._now())
        block = packet + bytes((self.link_id,)) + self.timestamp.to_bytes(6, "little")
        return block + hashlib.sha256(self._key + block).digest()[:6]

    def check(self, packet: bytes, system: int, component: int) -> str:
        """'' if the signed ``packet`` is genuine and new, else the refusal reason."""
        if hashlib.sha256(self._key + packet[:-6]).digest()[:6] != packet[-6:]:
            return "bad_signature"
        stamp = int.from_bytes(packet[-12:-6], "little")
        stream = (packet[-13], system, component)
        last = self.streams.get(stream)
        if last is None:
            # a new stream: at most one minute behind our clock (MAVLink signing spec)
            if stamp + _NEW_STREAM_LAG < max(self.timestamp, self._now()):
                return "replay"
        elif stamp <= last:
            return "replay"
        self.streams[stream] = stamp
        return ""
