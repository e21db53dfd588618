"""Benchmark of the post-flight analysis (``fsa``) on a long flight-stack tlog.

Run: ``python benchmarks/bench_analysis.py [--minutes 10] [--keep DIR] [--export] [--tlog FILE]``
(``--tlog``: analyse that log, for example one kept by ``--keep``, instead of synthesising one).

Synthesises a flight-stack tlog of ``--minutes`` at 512 Hz with the message mix of a real
``flightstack.tlog`` (per tick: HIL_STATE_QUATERNION, HIL_SENSOR, HIL_ACTUATOR_CONTROLS and the
DEBUG_FLOAT_ARRAY "FCS" record; ESC_TELEMETRY_1_TO_4 at 128 Hz, ATT_POS_MOCAP at 120 Hz with 2 %
loss, HEARTBEAT at 1 Hz, STATUSTEXT events with a rotor fault half-way), packed with the flight
stack's own codec and written with its TlogWriter. The signals are plausible, not flown: pitch
doublets, noisy tracking, chattering ``s`` inside its band with excursions in ``r``, low-passed
``nu_eq``, rotor speeds about hover. Then runs ``fsa analyze`` (figures, metrics.json,
summary.md) and ``fsa gains`` on it, each in a fresh process after a warm-up run on a short log
(so numba's compiled-kernel cache is warm), and prints for each the wall time and the peak
resident memory of that process (its own ``VmHWM``, which it writes at its exit). Nothing is
asserted.
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flightstack.mavlink.codec import Codec
from flightstack.mavlink.tlog import TlogWriter
from flightstack.mavlink.protocol import mavlink
from flightstack.mavlink.fcs import DEBUG_LAYOUT, DEBUG_NAME
from flightstack.mavlink.messages import END_OF_FLIGHT, ned_to_latlon
from flightstack.mavlink.protocol import layout

RATE_HZ = 512.0
EPOCH_US = 1_700_000_000_000_000
HOVER_RAD_S = 695.0
W_MIN, W_MAX = 3000 * 2 * math.pi / 60, 12000 * 2 * math.pi / 60
KS = (20.0, 20.0, 1.0, 1.0)


def _lowpass(x: np.ndarray, a: float) -> np.ndarray:
    """First-order low-pass along axis 0 (vectorised through scipy's lfilter)."""
    from scipy.signal import lfilter
    return lfilter([a], [1.0, a - 1.0], x, axis=0)


def synthesise(path: Path, minutes: float, seed: int = 1, fault_text: bool = True) -> dict:
    """Write a flight-stack tlog of ``minutes`` at 512 Hz to ``path``; returns its counts
    (``fault_text``: the rotor fault's STATUSTEXT half-way, else none: the fault then comes from
    the scenario given to the analysis)."""
    rng = np.random.default_rng(seed)
    n = int(round(minutes * 60 * RATE_HZ))
    dt = 1.0 / RATE_HZ
    t = np.arange(n) * dt
    t_us = np.round(t * 1e6).astype(np.int64)
    # commands: 10 deg pitch doublets every 20 s (sigmoid edges), level roll and yaw
    ph = np.mod(t, 20.0)
    sig = lambda x: 1.0 / (1.0 + np.exp(-x / 0.1))                                 # noqa: E731
    theta_c = np.deg2rad(10.0) * (sig(ph - 2.0) - 2 * sig(ph - 4.0) + sig(ph - 6.0))
    euler_c = np.column_stack([np.zeros(n), theta_c, np.zeros(n)])
    euler = _lowpass(euler_c, 0.02) + rng.normal(0, np.deg2rad(0.2), (n, 3))
    height = 1.0 + _lowpass(rng.normal(0, 0.05, n), 0.01)
    sigma = _lowpass(rng.normal(0, 1.0, (n, 4)), 0.01) * np.array([0.05, 0.1, 0.01, 0.005])
    band = 3.0 * np.array(KS) * dt
    s = rng.uniform(-0.6, 0.6, (n, 4)) * band                                   # chattering inside the band
    burst = (np.mod(t, 7.0) < 0.1)                                              # r leaves its band now and then
    s[burst, 2] += 4.0 * band[2] * np.sign(rng.normal(size=np.count_nonzero(burst)))
    nu_eq = np.clip(_lowpass(rng.normal(0, 1.0, (n, 4)), 0.005) * np.array([5.0, 15.0, 0.4, 0.6]),
                    -np.array(KS), np.array(KS))
    w = HOVER_RAD_S + _lowpass(rng.normal(0, 30.0, (n, 4)), 0.05) + rng.normal(0, 3.0, (n, 4))
    w_cmd = np.clip(w + rng.normal(0, 2.0, (n, 4)), W_MIN, W_MAX)
    u = w_cmd ** 2
    u0 = w ** 2
    u_smc = _lowpass(rng.normal(0, 2e3, (n, 4)), 0.2)
    sat = np.zeros((n, 4))
    fault_k = n // 2
    sat[fault_k:fault_k + 150, 0] = -1.0                                       # a short saturation after the fault
    dbg = np.zeros((n, 58))
    L = DEBUG_LAYOUT
    dbg[:, L["sigma"]], dbg[:, L["s"]], dbg[:, L["nu_eq"]] = sigma, s, nu_eq
    dbg[:, L["omega_dot0"]] = rng.normal(0, 0.5, (n, 3))
    dbg[:, L["u0"]], dbg[:, L["du"]], dbg[:, L["u"]] = u0, u - u0, u
    dbg[:, L["omega_c"]] = np.gradient(euler_c, dt, axis=0) * 2.0
    dbg[:, L["thrust_c"].start] = 9.81
    dbg[:, L["euler_c_rad"]], dbg[:, L["height_c_m"].start] = euler_c, 1.0
    dbg[:, L["euler_est_rad"]], dbg[:, L["height_est_m"].start] = euler, height
    dbg[:, L["w_cmd"]], dbg[:, L["u_smc"]], dbg[:, L["saturated"]] = w_cmd, u_smc, sat
    dbg[:, L["esc_fresh"].start], dbg[:, L["mocap_age_s"].start] = 1.0, np.mod(t, 1 / 120.0) + 0.0058
    quat = _quat(euler)
    plant, stack, log = Codec(100, 1), Codec(1, 1), Codec(1, 1)
    tlog = TlogWriter(path)
    counts = {"ticks": n, "mocap": 0, "esc": 0}
    next_frame = 0
    lat, lon = ned_to_latlon(0.0, 0.0)
    M = mavlink
    texts = {1: "controller engaged in flight (bumpless)", n - 1: f"{END_OF_FLIGHT} (end of flight)"}
    if fault_text:
        texts[fault_k] = "FAULT: rotor 3 effectiveness 50 %"
    # the per-tick messages packed by the codec's compiled lane (encode_array: byte for byte what
    # encode_values gives), their wire values built a block of ticks at a time
    l_hsq, l_hs = layout(M.MAVLink_hil_state_quaternion_message), layout(M.MAVLink_hil_sensor_message)
    l_hac, l_dbg = layout(M.MAVLink_hil_actuator_controls_message), layout(M.MAVLink_debug_float_array_message)
    name = list(DEBUG_NAME) + [0] * (10 - len(DEBUG_NAME))
    block = 4096
    for k0 in range(0, n, block):
        k1 = min(n, k0 + block)
        nb = k1 - k0
        tu_b = t_us[k0:k1].astype(np.float64)[:, None]
        z = np.zeros((nb, 1))
        v_hsq = np.hstack([tu_b, quat[k0:k1], np.zeros((nb, 3)), z + lat, z + lon,
                           np.round(height[k0:k1] * 1000)[:, None], np.zeros((nb, 7)), z - 1000])
        v_hs = np.hstack([tu_b, np.tile([0.0, 0.0, -9.81, 0, 0, 0, 0, 0, 0, 1013.25, 0.0, 0.0, 20.0, 0x3F, 0],
                                        (nb, 1))])
        v_hac = np.hstack([tu_b, z + 1, (w_cmd[k0:k1] - W_MIN) / (W_MAX - W_MIN), np.zeros((nb, 12)), z + 128])
        v_dbg = np.hstack([tu_b, z + 1, np.tile(name, (nb, 1)), dbg[k0:k1]])
        for j in range(nb):
            k = k0 + j
            stamp = EPOCH_US + int(t_us[k])
            tu = int(t_us[k])
            pk = []
            if t[k] * 120.0 + 1e-9 >= next_frame:
                next_frame = int(math.floor(t[k] * 120.0 + 1e-9)) + 1
                if rng.random() > 0.02:
                    q = quat[k].tolist()
                    pk.append(plant.encode_values(M.MAVLink_att_pos_mocap_message, tu, *q, 0.0, 0.0, -height[k],
                                                  *([float("nan")] + [0.0] * 20)))
                    counts["mocap"] += 1
            if k % 4 == 0:
                rpm = [int(round(v * 60 / (2 * math.pi))) for v in w[k].tolist()]
                pk.append(plant.encode_values(M.MAVLink_esc_telemetry_1_to_4_message, *([0] * 12), *rpm, *([0] * 8)))
                counts["esc"] += 1
            pk.append(plant.encode_array(l_hsq, v_hsq[j]))
            pk.append(plant.encode_array(l_hs, v_hs[j]))
            if k % 512 == 0:
                pk.append(stack.encode_values(M.MAVLink_heartbeat_message, 0, 2, 0, 129, 4, 3))
            if k in texts:
                pk.append(stack.encode(M.MAVLink_statustext_message(5, texts[k].encode()[:50], 0, 0)))
            pk.append(stack.encode_array(l_hac, v_hac[j]))
            pk.append(log.encode_array(l_dbg, v_dbg[j]))
            for p_ in pk:
                tlog.write(stamp, p_)
            if k % 1024 == 0:
                tlog.flush()
    tlog.close()
    counts["bytes"] = path.stat().st_size
    return counts


def _quat(euler: np.ndarray) -> np.ndarray:
    cr, sr = np.cos(euler[:, 0] / 2), np.sin(euler[:, 0] / 2)
    cp, sp = np.cos(euler[:, 1] / 2), np.sin(euler[:, 1] / 2)
    cy, sy = np.cos(euler[:, 2] / 2), np.sin(euler[:, 2] / 2)
    return np.column_stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


#: runs ``fsa ARGS`` and, at its exit, writes the process's own peak resident memory (``VmHWM``
#: of /proc/self/status, kB) to stderr. Not ``ru_maxrss`` from ``os.wait4``: Linux folds the
#: parent's resident set into a child's ``maxrss`` at exec, so a child of this benchmark after it
#: has synthesised a long log (a GB in memory) would report the benchmark's size, not its own.
_FSA_WITH_PEAK = ("import sys\n"
                  "from tools.cli import main\n"
                  "try:\n"
                  "    rc = main(sys.argv[1:])\n"
                  "finally:\n"
                  "    hwm = [ln for ln in open('/proc/self/status') if ln.startswith('VmHWM:')]\n"
                  "    sys.stderr.write('\\nPEAK_KB ' + hwm[0].split()[1] + '\\n')\n"
                  "sys.exit(rc)\n")


def _run(args: list) -> tuple[float, float, int]:
    """(wall s, peak resident memory MB, exit status) of one ``fsa ARGS`` process (its own
    ``VmHWM``, written by it at its exit)."""
    with tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-c", _FSA_WITH_PEAK] + args, stdout=subprocess.DEVNULL, stderr=err)
        rc = p.wait()
        wall = time.perf_counter() - t0
        err.seek(0)
        text = err.read()
    peak = [ln.split()[1] for ln in text.splitlines() if ln.startswith("PEAK_KB ")]
    if rc != 0:
        print(text, file=sys.stderr)
    return wall, (int(peak[-1]) / 1024.0 if peak else float("nan")), rc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--keep", help="write the tlog and the outputs here (default: a temporary folder)")
    ap.add_argument("--export", action="store_true", help="also time fsa export --csv")
    ap.add_argument("--tlog", help="analyse this tlog (e.g. kept by --keep) instead of synthesising one")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(a.keep or tmp)
        root.mkdir(parents=True, exist_ok=True)
        fsa = []                                         # fsa's arguments (_run starts fsa)
        ks = ",".join(f"{v:g}" for v in KS)
        small = root / "warmup.tlog"
        synthesise(small, 1.0 / 60.0)
        _run(fsa + ["analyze", str(small), "--out", str(root / "warmup"), "--ks", ks, "--quiet"])
        if a.tlog:
            big = Path(a.tlog)
            print(f"analysing {big}: {big.stat().st_size / 1e6:.0f} MB")
        else:
            big = root / "flightstack.tlog"
            t0 = time.perf_counter()
            c = synthesise(big, a.minutes)
            print(f"synthesised {a.minutes:g} min at {RATE_HZ:g} Hz: {c['ticks']} ticks, {c['bytes'] / 1e6:.0f} MB "
                  f"({c['esc']} ESC, {c['mocap']} mocap records) in {time.perf_counter() - t0:.0f} s")
        size_mb = big.stat().st_size / 1e6
        wall, rss, rc = _run(fsa + ["analyze", str(big), "--out", str(root / "analysis"), "--ks", ks, "--quiet"])
        print(f"fsa analyze (read, metrics, gain advice, 5 figures, summary): {wall:.1f} s wall, "
              f"peak RSS {rss:.0f} MB, exit {rc}; per MB of log: {wall / size_mb * 1e3:.0f} ms, "
              f"{rss / size_mb:.2f} MB")
        wall, rss, rc = _run(fsa + ["gains", str(big), "--ks", ks, "--quiet"])
        print(f"fsa gains: {wall:.1f} s wall, peak RSS {rss:.0f} MB, exit {rc}; per MB of log: "
              f"{wall / size_mb * 1e3:.0f} ms, {rss / size_mb:.2f} MB")
        if a.export:
            wall, rss, rc = _run(fsa + ["export", str(big), "--csv", str(root / "csv"), "--quiet"])
            print(f"fsa export --csv: {wall:.1f} s wall, peak RSS {rss:.0f} MB, exit {rc}")
        print(f"cpu count {os.cpu_count()}; tlog kept in {root}" if a.keep else f"cpu count {os.cpu_count()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
