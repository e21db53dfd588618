"""A ground station that floods the vehicle (``tests/flood.py``) takes neither the control loop's
determinism nor more than its input budget."""
from __future__ import annotations

import numpy as np
import pytest
from flood import Flood
from inprocess import udp_socket

from flightstack.config import load_stack
from sitl.launcher import fly_mavlink
from support import scenario_copy
from tools.flightdata import load_flight_data

pytestmark = pytest.mark.slow   # two-process SITL flights


def test_a_flooded_lockstep_flight_is_the_flight_without_the_flood(tmp_path):
    """``flight_fault55`` in lockstep, its ground-station port flooded from the first HEARTBEAT on
    (broken CRCs with NaN/inf payloads, garbage up to 64 KB, 60 KB datagrams of HEARTBEATs signed
    with a key the vehicle does not have), against the same flight with a silent ground station:
    the plant history and both tlogs are byte-identical; the ground-station link refused the
    flood, never handled more packets in a tick than its budget, and stopped on its budget."""
    sc = scenario_copy(tmp_path, "flight_fault55", 1.5)
    with Flood(seed=3) as flood:
        flooded = fly_mavlink(str(sc), tmp_path / "flood", timeout_s=300, gcs=flood.address)
    quiet = udp_socket()
    try:
        clean = fly_mavlink(str(sc), tmp_path / "clean", timeout_s=120,
                            gcs=f"127.0.0.1:{quiet.getsockname()[1]}")
    finally:
        quiet.close()
    assert flooded["sitl"]["ticks"] == clean["sitl"]["ticks"] == 768
    assert min(flood.sent.values()) > 0
    gcs = flooded["flightstack"]["gcs"]["link"]
    budget = load_stack("default")["input"]
    assert gcs["refused"] > 100 and gcs["bad_crc"] > 0 and gcs["garbage"] > 0
    assert gcs["cut_after_refusal"] > 0 and gcs["budget_spent"] > 0
    assert 0 < gcs["most_packets"] <= budget["gcs_max_packets"]
    print(f"ground-station input per tick (budget {budget['gcs_max_s'] * 1e6:.0f} us): CPU time "
          f"p50 {gcs['input_cpu']['p50_us']:.0f} us, p99 {gcs['input_cpu']['p99_us']:.0f} us, "
          f"max {gcs['input_cpu']['max_us']:.0f} us; wall time p99 {gcs['input']['p99_us']:.0f} us, "
          f"max {gcs['input']['max_us']:.0f} us over {gcs['input']['calls']} calls; "
          f"{sum(flood.sent.values())} datagrams sent ({flood.sent}), {gcs['datagrams']} read, "
          f"plant retries {flooded['sitl']['retries']}")
    a = load_flight_data(tmp_path / "flood" / "plant_history.npz")
    b = load_flight_data(tmp_path / "clean" / "plant_history.npz")
    for key in a.signals:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for log in ("flightstack.tlog", "sitl.tlog"):
        assert (tmp_path / "flood" / log).read_bytes() == (tmp_path / "clean" / log).read_bytes(), log
