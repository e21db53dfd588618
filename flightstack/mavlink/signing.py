"""MAVLink 2 signing (``../shared/reference/mavlink.md``): the key file, and the signing state of
one endpoint.

With a :class:`Signing` key every sent packet carries the 13-byte signature block (link id,
48-bit timestamp in 10 us units since 2015-01-01, first 6 bytes of SHA-256(key + packet)); a
received packet must carry a valid one (compared in constant time), and it must be new:

- on a stream already seen (link id, system, component), a timestamp newer than the stream's
  last one; the signature is checked before the stream's timestamp moves, so a forged packet
  cannot advance it;
- on a new stream, a timestamp at most a minute behind this endpoint's clock (the MAVLink
  signing specification) and not before this endpoint started: a sequence recorded before a
  restart is not accepted as a new stream after it. A sender whose clock is behind this one's
  by ``d`` is heard ``d`` after this endpoint starts (keep the clocks synchronised).

The send timestamp follows the wall clock and never goes below the last one used; it runs ahead
of the clock only while more than 100,000 packets a second are signed on one link (the busiest
link here, a lockstep plant link at about 30 times real time, signs about 40,000), so a restarted
process, whose clock is later than every stamp its predecessor sent, never goes back. A clock
before 2015 (the timestamps' epoch) is refused: timestamps from 1 would repeat at every start.

The codec (:mod:`flightstack.mavlink.codec`) signs and checks with it.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import stat
import string
import sys
import time

__all__ = ["Signing", "load_signing_key", "KEY_FILE_FORMAT", "signing_clock"]

_SIGN_EPOCH_UNIX_S = 1420070400          # 2015-01-01 00:00:00 UTC
_NEW_STREAM_LAG = 6_000_000              # one minute in timestamp units (10 us)
_SIGNATURE_LEN = 13                      # link id, 6-byte timestamp, 6-byte signature

KEY_FILE_FORMAT = ("one line: 64 hexadecimal digits (the key), or a passphrase of printable ASCII "
                   "that is not only hex digits (hashed with SHA-256 as MAVProxy's 'signing setup' does)")
_HEX = frozenset(string.hexdigits)
_PRINTABLE = frozenset(string.printable) - frozenset("\t\n\r\x0b\x0c")


def signing_clock() -> int:
    """The wall clock in signing-timestamp units: 10 us since 2015-01-01 00:00 UTC (negative
    before)."""
    return int((time.time() - _SIGN_EPOCH_UNIX_S) * 1e5)


def _refuse(path, why: str) -> ValueError:
    return ValueError(f"signing key file {path}: {why} (expected {KEY_FILE_FORMAT})")


def _looks_like_hex(line: str) -> bool:
    """Hex digits written another way: a 0x prefix, or separated by ':', '-', ' ' or ','."""
    body = line[2:] if line[:2] in ("0x", "0X") else line
    for sep in ":-, ":
        body = body.replace(sep, "")
    return bool(body) and set(body) <= _HEX and body != line


def load_signing_key(path, warn=None) -> bytes:
    """The 32-byte secret key in the key file ``path`` (format: :data:`KEY_FILE_FORMAT`).

    A final newline (LF or CRLF) is allowed. Refused with a ValueError naming the file and saying
    why: a file that cannot be read, an empty one, more than one line, characters that are not
    printable ASCII, spaces at either end, a '#' (a key file has no comments), a hex key in
    another notation (``0x``, separators) or of a length other than 64 digits, and text of only
    hex digits that is not 64 of them: ambiguous content never silently becomes a passphrase.
    A file that other users may read or write gets a warning, through ``warn(text)`` (default:
    a line on stderr). The key is never printed.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
            mode = os.fstat(f.fileno()).st_mode
    except OSError as exc:
        raise ValueError(f"signing key file {path}: {exc.strerror}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        text = (f"warning: signing key file {path} is open to other users (mode {stat.S_IMODE(mode):04o}); "
                f"chmod 600 {path}")
        (warn or (lambda t: print(t, file=sys.stderr)))(text)
    body = raw[:-2] if raw.endswith(b"\r\n") else raw[:-1] if raw.endswith(b"\n") else raw
    if not body:
        raise _refuse(path, "empty")
    try:
        line = body.decode("ascii")
    except UnicodeDecodeError:
        raise _refuse(path, "not ASCII") from None
    if "\n" in line or "\r" in line:
        raise _refuse(path, "more than one line")
    if not set(line) <= _PRINTABLE:
        raise _refuse(path, "a control character")
    if line != line.strip():
        raise _refuse(path, "spaces at the start or end of the line")
    if "#" in line:
        raise _refuse(path, "a '#': a key file has no comments")
    if set(line) <= _HEX:
        if len(line) != 64:
            raise _refuse(path, f"{len(line)} hex digits (a key has 64; a passphrase is not only hex digits)")
        return bytes.fromhex(line)
    if _looks_like_hex(line):
        raise _refuse(path, "a hex key in another notation (write the 64 digits alone, no 0x, no separators)")
    return hashlib.sha256(body).digest()


class Signing:
    """MAVLink 2 signing state of one endpoint.

    Parameters
    ----------
    key : bytes, 32-byte secret key (see :func:`load_signing_key`)
    link_id : int, 0..255, this endpoint's link id in the signature block
    clock : callable returning the time in timestamp units (:func:`signing_clock`)

    Raises ValueError if the clock reads before 2015.
    """

    def __init__(self, key: bytes, link_id: int = 0, clock=signing_clock):
        if len(key) != 32:
            raise ValueError("signing key: expected 32 bytes")
        self._key = key
        self.link_id = link_id
        self._clock = clock
        self.started = clock()            # new streams stamped before this are replays
        if self.started <= 0:
            raise ValueError("MAVLink signing: the system clock reads before 2015-01-01, the signing "
                             "timestamps' epoch; set the clock")
        self.timestamp = self.started     # last timestamp sent, 10 us units since 2015-01-01
        self.streams: dict = {}           # (link id, system, component) -> last timestamp accepted

    def __repr__(self) -> str:             # the key never appears in a log or a traceback
        return f"Signing(link_id={self.link_id}, key=<hidden>)"

    def sign(self, packet: bytes) -> bytes:
        """``packet`` (header with the signed flag set, payload, CRC) with its signature block."""
        self.timestamp = max(self.timestamp + 1, self._clock())
        block = packet + bytes((self.link_id,)) + self.timestamp.to_bytes(6, "little")
        return block + hashlib.sha256(self._key + block).digest()[:6]

    def resign(self, packet: bytes) -> bytes:
        """A signed ``packet`` of ours signed again with a fresh timestamp: the same packet sent
        again (a retry) that the receiver does not refuse as a replay."""
        return self.sign(packet[:-_SIGNATURE_LEN])

    def check(self, packet: bytes, system: int, component: int) -> str:
        """'' if the signed ``packet`` is genuine and new, else the refusal reason."""
        if not hmac.compare_digest(hashlib.sha256(self._key + packet[:-6]).digest()[:6], packet[-6:]):
            return "bad_signature"
        stamp = int.from_bytes(packet[-12:-6], "little")
        stream = (packet[-13], system, component)
        last = self.streams.get(stream)
        if last is None:
            # a new stream: not from before we started, at most one minute behind our clock
            if stamp < self.started or stamp + _NEW_STREAM_LAG < max(self.timestamp, self._clock()):
                return "replay"
        elif stamp <= last:
            return "replay"
        self.streams[stream] = stamp
        return ""
