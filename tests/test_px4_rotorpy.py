"""The peer test of PX4's simulator API against code no one here wrote: RotorPy 3's PX4Multirotor
(PX4's SIH quad X) as the simulator, this project's flight stack (INDI-SMC/SMDO) as its autopilot
over TCP, the rotor loss applied inside RotorPy (tests/rotorpy_px4.py; docs/px4_api.md). Two
14 s flights (about 2 minutes of RotorPy in pure Python each): rotor 1 at 50 % (the issue's loss:
a trim 10 rad/s under the limit; it does not hold, here or on this plant with the same physics)
and at 75 % (a trim 191 rad/s under it: it holds)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from flightstack.mavlink.tlog import read_tlog
from support import free_tcp_port


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    pytest.importorskip("rotorpy")
    from rotorpy_px4 import fly
    out = tmp_path_factory.mktemp("rotorpy") / "rp"
    return out, fly("rotorpy_sihsim", out, port=free_tcp_port())


@pytest.fixture(scope="module")
def flight_fault25(tmp_path_factory):
    pytest.importorskip("rotorpy")
    from rotorpy_px4 import fly
    out = tmp_path_factory.mktemp("rotorpy25") / "rp"
    return out, fly("rotorpy_sihsim_fault25", out, port=free_tcp_port())


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_rotorpy_px4multirotor_flies_the_doublet_and_meets_the_rotor_loss(flight):
    """From hover at 1 m: the pitch doublet tracked (RotorPy's truth, 1 s to the fault: attitude
    RMS error under 0.5 deg), every step answered in lockstep, and at the fault (rotor 1 at 50 %
    from 8 s) the stack drives the weakened rotor from its hover 0.70 to its limit within 0.2 s;
    fsa analyses the stack's tlog."""
    out, peer = flight
    assert peer["exit"].startswith("Timeout") and peer["stack_returncode"] == 0
    assert max(peer["truth"]["rms_error_before_fault_deg"].values()) < 0.5
    log = read_tlog(out / "flightstack.tlog", ["HIL_ACTUATOR_CONTROLS"])
    assert log.counts["HIL_ACTUATOR_CONTROLS"] >= peer["steps"] - 2
    a = log.get("HIL_ACTUATOR_CONTROLS")
    t, c = a["time_usec"] * 1e-6, a["controls"][:, :4]
    assert c[(t > 6.5) & (t < 7.99)].mean(axis=0) == pytest.approx([0.70] * 4, abs=0.03)
    assert c[(t > 8.0) & (t < 8.2)][:, 0].max() > 0.98
    m = json.loads((out / "fsa" / "metrics.json").read_text())
    assert np.isfinite(m["rms_error_deg"]["theta"]) and len(m["sliding_lost_s"]) == 4


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="does not hold (docs/px4_api.md): the SIH quad's trim with rotor 1 at 50 % is "
                   "990 of its 1000 rad/s; with no rotor inertia (as RotorPy and PX4 SIH model it) no K_s up to "
                   "10000 holds it on this project's plant either (sitl tune rotorpy_sihsim): both crash about 1.5 s "
                   "after the fault")
def test_rotorpy_px4multirotor_holds_the_rotor_at_half_effectiveness(flight):
    out, peer = flight
    assert not peer["truth"]["crashed"]
    assert max(peer["truth"]["rms_error_after_fault_deg"].values()) < 5.0


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_rotorpy_px4multirotor_holds_a_quarter_loss_of_a_rotor(flight_fault25):
    """Rotor 1 at 75 % from 8 s (191 rad/s of trim margin): no crash on RotorPy's truth, the
    attitude within 1 deg RMS of its command after the fault, sliding held (fsa: no channel off
    its band for longer than 0.1 s) and the weakened rotor's command raised to its new trim
    (hover 0.70 / sqrt(0.75) = 0.81)."""
    out, peer = flight_fault25
    assert peer["exit"].startswith("Timeout") and peer["stack_returncode"] == 0
    assert not peer["truth"]["crashed"] and abs(peer["truth"]["final_height_m"] - 1.0) < 0.1
    assert max(peer["truth"]["rms_error_after_fault_deg"].values()) < 1.0
    m = json.loads((out / "fsa" / "metrics.json").read_text())
    assert max(m["sliding_lost_post_fault_s"]) <= 0.1
    log = read_tlog(out / "flightstack.tlog", ["HIL_ACTUATOR_CONTROLS"])
    a = log.get("HIL_ACTUATOR_CONTROLS")
    t, c = a["time_usec"] * 1e-6, a["controls"][:, :4]
    assert c[(t > 12.0) & (t < 14.0)][:, 0].mean() == pytest.approx(0.70 / np.sqrt(0.75), abs=0.03)
