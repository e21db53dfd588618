"""The two lanes of a MAVLink endpoint's receive path (:class:`flightstack.mavlink.udp.MavUdp`).

- :class:`HotLane`: what the compiled scan (:func:`flightstack.mavlink.wire.scan`) of one
  endpoint works with: its message selection (the ``hot_types``, unpacked into float64 values,
  and the ``log_only_types``, only checked and logged) as the scan's tables, the accepted system
  id as the scan takes it, whether a datagram may be taken whole (plain), and the scan's output
  arrays (records, values). The endpoint calls the kernel itself with these (one call per
  datagram, no Python call between).
- :class:`Mavlink1Lane`: pymavlink's byte-wise parser for the rest of a datagram the compiled
  scan cannot cut (MAVLink 1 packets, garbage, a packet cut short), with the same refusals.

:func:`message_ids` and :func:`hot_layouts` are the message selection both endpoints (UDP and
:class:`flightstack.mavlink.tcp.MavTcp`) build from message names.
"""
from __future__ import annotations

import numpy as np

from flightstack.mavlink import wire
from flightstack.mavlink.codec import Fields, RawPacket
from flightstack.mavlink.protocol import MAGIC_V1, MAGIC_V2, layout, mavlink

__all__ = ["HotLane", "Mavlink1Lane", "hot_layouts", "message_ids"]


def message_ids(names) -> frozenset:
    """The message ids of the message ``names`` (``"HIL_SENSOR"``, ...)."""
    return frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in names)


def hot_layouts(names) -> dict:
    """The wire layouts (:class:`~flightstack.mavlink.protocol.Layout`) of the message ``names``
    by message id."""
    return {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): layout(mavlink.mavlink_map[
        getattr(mavlink, f"MAVLINK_MSG_ID_{name}")]) for name in names}


class HotLane:
    """The compiled scan's view of one endpoint, and the arrays it writes.

    Parameters
    ----------
    hot_types : message names unpacked by the scan (returned as
        :class:`~flightstack.mavlink.codec.Fields`, float64 values in wire order)
    log_only_types : message names only checked, counted and logged
    accept_system : int or None, the only system id accepted (None: any)
    plain_ok : bool, the scan may take a datagram whole (see :func:`flightstack.mavlink.wire.scan`):
        only from one system that is not the endpoint's own (no reflection can pass it) on an
        unsigned link
    max_packets : int, rows of :attr:`records`: packets per scan of a datagram

    Attributes
    ----------
    hot : dict, message id -> Layout of the hot types
    log_only : frozenset of the log-only message ids
    kinds, tables : the scan's per-id kinds and the hot layouts' tables (:func:`wire.hot_lane_tables`)
    accept : int, :attr:`accept_system` as the scan takes it (-1: any)
    plain_ok : bool
    records : (max_packets, 7) int64, the scan's rows (:data:`wire.RECORD_FIELDS`)
    values : float64, the hot packets' values the scan unpacked (64 per row)
    no_single : empty float64, the scan's ``single`` when no single-packet target is given
    scan : the compiled :func:`wire.scan` (bound kernel)
    """

    def __init__(self, hot_types, log_only_types, accept_system, plain_ok: bool, max_packets: int):
        self.hot = hot_layouts(hot_types)
        self.log_only = message_ids(log_only_types)
        self.kinds, self.tables = wire.hot_lane_tables(self.hot.values(), self.log_only)
        self.accept = -1 if accept_system is None else accept_system
        self.plain_ok = plain_ok
        self.records = np.zeros((max_packets, len(wire.RECORD_FIELDS)), dtype=np.int64)
        self.values = np.zeros(max_packets * 64)
        self.no_single = np.zeros(0)
        self._views: dict = {}
        self.scan = wire.kernels()["scan"]

    def records_for(self, left: int):
        """The rows of :attr:`records` for ``left`` more packets (at least one; all of them if
        ``left`` is at least their number)."""
        if left >= len(self.records):
            return self.records
        view = self._views.get(left)
        if view is None:                   # a view per count (at most max_packets): slicing costs
            view = self._views[left] = self.records[:max(left, 1)]
        return view

    def light(self, m):
        """A pymavlink message of a hot or log-only type (from the byte-wise parser) as the
        compiled lane gives it: Fields or RawPacket; any other message as it is."""
        mid = m.get_msgId()
        if mid in self.log_only:
            return RawPacket(m.get_type(), bytes(m.get_msgbuf()))
        lay = self.hot.get(mid)
        if lay is None:
            return m
        payload = np.frombuffer(bytes(m.get_payload()), dtype=np.uint8)
        values = np.empty(lay.n_values)
        wire.kernels()["unpack_payload"](payload, 0, min(len(payload), lay.size), lay.table, values)
        return Fields(lay, values, bytes(m.get_msgbuf()))


class Mavlink1Lane:
    """pymavlink's byte-wise parser for what the compiled scan cannot cut, with the endpoint's
    refusals.

    Parameters
    ----------
    codec : the endpoint's :class:`~flightstack.mavlink.codec.Codec` (its ids, its signing)
    accept_system : int or None, the only system id accepted (None: any)
    lane : the endpoint's :class:`HotLane` (its hot and log-only types come back as it gives them)
    """

    def __init__(self, codec, accept_system, lane: HotLane):
        self.codec, self.accept_system, self.lane = codec, accept_system, lane
        self.mav = mavlink.MAVLink(None, srcSystem=codec.system_id, srcComponent=codec.component_id)
        self.mav.robust_parsing = True                         # MAVLink 1 and damaged datagram tails

    def parse(self, data: bytes, end: int, n: int, checked: list, st, budget) -> None:
        """The rest of a datagram the compiled scan could not cut, ``data[end:n]``: a MAVLink 2
        packet cut short (``truncated``), MAVLink 1 packets (parsed by pymavlink, one at a time,
        up to the first refused one or the budget; never on a signed link: ``unsigned``), or
        garbage (counted once; the rest of the datagram is dropped). Accepted messages are
        appended to ``checked``, refusals counted in ``st`` (LinkStats), packets taken from
        ``budget`` (:class:`~flightstack.mavlink.udp.InputBudget`, the call under way)."""
        first = data[end]
        if first == MAGIC_V2:
            st.truncated += 1
            return
        if first != MAGIC_V1:
            st.garbage += 1
            return
        if self.codec.signing is not None:            # MAVLink 1: not verifiable
            st.unsigned += 1
            return
        mav, own, accept = self.mav, (self.codec.system_id, self.codec.component_id), self.accept_system
        refused = False
        try:
            m = mav.parse_char(data[end:n])
            begun = end > 0                           # packets of this datagram handled already
            while m is not None:
                if begun and budget.spent():
                    st.over_budget += 1
                    refused = True
                    break
                budget.packets_left -= 1
                t = m.get_type()
                system = m.get_srcSystem()
                why = ""
                if t == "BAD_DATA":
                    why = "bad_crc" if "CRC" in getattr(m, "reason", "") else "garbage"
                elif t.startswith("UNKNOWN"):
                    why = "unknown_id"
                elif (system, m.get_srcComponent()) == own:
                    why = "reflected"
                    st.own_heartbeats += t == "HEARTBEAT"
                elif accept is not None and system != accept:
                    why = "wrong_system"
                if why:
                    setattr(st, why, getattr(st, why) + 1)
                    refused = True
                    break
                checked.append(self.lane.light(m))
                begun = True
                m = mav.parse_char(b"")
        except Exception:                 # pymavlink raises on some malformed input despite robust mode
            st.garbage += 1
            refused = True
        if not refused and mav.buf_len() > 0:
            st.truncated += 1
        self.reset()

    def reset(self) -> None:
        """Forget any partial packet: UDP datagrams are independent."""
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
