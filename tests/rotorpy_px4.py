"""The peer flight: RotorPy 3's ``PX4Multirotor`` (code no one here wrote) as the simulator of PX4's
simulator API, this project's flight stack as its autopilot (``flightstack run --simulator px4://``).

    .venv/bin/python -m tests.rotorpy_px4 [--scenario rotorpy_sihsim] [--out runs/rotorpy_px4]

RotorPy opens the TCP server (``tcpin``), waits for the stack's HEARTBEAT and then, every step of
its ``Environment`` (``sim_rate`` = the scenario's control rate), sends HIL_STATE_QUATERNION and
HIL_SENSOR and blocks for HIL_ACTUATOR_CONTROLS (``omega = control * rotor_speed_max``).

What this driver adds, each a wrapper around RotorPy's own code, never a copy of it:

- the scenario's fault (``faults[0]``: rotor, remaining effectiveness ``mu``, time): from that
  time the rotor's speed command is scaled by ``sqrt(mu)`` inside the vehicle's step (thrust
  ``k_eta w^2`` and yaw moment ``k_m w^2`` are both scaled by ``mu``: a rotor that has lost
  ``1 - mu`` of its effectiveness), by a class between ``PX4Multirotor`` and ``Multirotor``;
- RotorPy's lockstep waits at most 10 ms for the answer and then flies zeros for the step (and
  takes the late answer a step later, for the rest of the flight); on a shared machine that would
  test the machine, not the controller, so the wait is ``LOCKSTEP_WAIT_S``, as PX4's lockstep
  waits; the answers that took longer than RotorPy's 10 ms are counted (``late_answers``);
- the initial state: trimmed hover at the scenario's ``initial_height_m`` (rotors at the hover
  speed), heading north (the mission's heading);
- the integrator: RK45 instead of RotorPy's default Radau (the SIH quad has no stiff mode; about
  1.5x faster in pure Python).

Writes OUT/flightstack.tlog (the stack's), OUT/flightstack_stats.json, OUT/rotorpy.npz (RotorPy's
truth: time, position ENU, quaternion FLU->ENU (x, y, z, w), rotor speeds), OUT/peer.json
(real-time factor, wall time, late answers, exit status) and the ``fsa analyze`` folder OUT/fsa.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LOCKSTEP_WAIT_S = 2.0


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def make_vehicle(quad_params, fault, height_m: float, port: int):
    """A PX4Multirotor (TCP server on ``port``) in trimmed hover at ``height_m``, with ``fault``
    (rotor 1..4 in RotorPy's = PX4's numbering, mu, time s) applied inside its step."""
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.vehicles.px4_multirotor import PX4Multirotor

    class _RotorLoss(Multirotor):
        """Between PX4Multirotor and Multirotor: the step PX4Multirotor calls with the autopilot's
        command, with the faulty rotor's command scaled by sqrt(mu) from the fault time."""

        def step(self, state, control, t_step):
            if fault is not None and self.t >= fault[2] - 1e-9:
                cmd = np.array(control["cmd_motor_speeds"], dtype=float)
                cmd[fault[0] - 1] *= math.sqrt(fault[1])
                control = {"cmd_motor_speeds": cmd}
            return super().step(state, control, t_step)

    class PeerVehicle(PX4Multirotor, _RotorLoss):
        late_answers = 0

        def _fetch_latest_px4_control(self, blocking: bool = True):
            t0 = time.perf_counter()
            msg = self.conn.recv_match(type="HIL_ACTUATOR_CONTROLS", blocking=blocking, timeout=LOCKSTEP_WAIT_S)
            if time.perf_counter() - t0 > 0.01:
                PeerVehicle.late_answers += 1
            if msg is not None:
                return {"cmd_motor_speeds": [c * self.rotor_speed_max for c in msg.controls[:self.num_rotors]]}
            return None

    w_hover = math.sqrt(quad_params["mass"] * 9.81 / (quad_params["num_rotors"] * quad_params["k_eta"]))
    # heading north (RotorPy's world is ENU, its body FLU: the identity faces east), psi = 0 in NED
    initial = {"x": np.array([0.0, 0.0, height_m]), "v": np.zeros(3),
               "q": np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]),
               "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(quad_params["num_rotors"], w_hover)}
    return PeerVehicle(quad_params, initial_state=initial, mavlink_url=f"tcpin:127.0.0.1:{port}", lockstep=True,
                       enable_ground=True, integrator_kwargs={"method": "RK45", "max_step": 0.01})


def fly(scenario: str, out: Path, port: int = 4560, duration_s: float | None = None, imu_noise: bool = True) -> dict:
    """Fly ``scenario`` (its airframe must be RotorPy's sihsim_quadx) against RotorPy; returns peer.json's dict."""
    os.environ.setdefault("MAVLINK20", "1")             # pymavlink (RotorPy's link): MAVLink 2, as the API
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.px4_sihsim_quadx_params import quad_params
    from sitl.config import load_scenario

    sc = load_scenario(scenario)
    data = sc.data
    rate = data["scenario"]["control_rate_hz"]
    duration = duration_s or data["scenario"]["duration_s"]
    h = data["scenario"]["initial_height_m"]
    faults = data["faults"]
    fault = (int(faults[0]["rotor"]), float(faults[0]["effectiveness"]), float(faults[0]["time_s"])) if faults else None
    out.mkdir(parents=True, exist_ok=True)
    stack_log = open(out / "flightstack.out", "w")
    stack = subprocess.Popen([_bin("flightstack"), "run", str(sc.path), "--simulator", f"px4://127.0.0.1:{port}",
                              "--gcs", "none", "--log", str(out)], stdout=stack_log, stderr=subprocess.STDOUT,
                             cwd=ROOT)
    try:
        vehicle = make_vehicle(quad_params, fault, h, port)       # waits for the stack's HEARTBEAT
        vehicle._enable_imu_noise = imu_noise                     # RotorPy's default: on (a diagnosis: off)
        env = Environment(vehicle=vehicle, controller=SE3Control(quad_params),
                          trajectory=HoverTraj(x0=np.array([0.0, 0.0, h])), sim_rate=rate)
        t0 = time.perf_counter()
        res = env.run(t_final=duration, terminate=False)
        wall = time.perf_counter() - t0
        vehicle.conn.close()                                      # the end of the flight for the stack
        stack.wait(timeout=60)
    finally:
        if stack.poll() is None:
            stack.terminate()
            stack.wait(timeout=10)
        stack_log.close()
    st = res["state"]
    np.savez(out / "rotorpy.npz", t_s=res["time"], x_enu_m=st["x"], q_xyzw=st["q"], rotor_speeds=st["rotor_speeds"])
    peer = {"scenario": sc.name, "simulated_s": float(res["time"][-1]), "wall_s": wall,
            "real_time_factor": float(res["time"][-1]) / wall, "late_answers": PeerVehicle_late(vehicle),
            "steps": int(len(res["time"])), "exit": str(res["exit"].value), "fault": fault,
            "stack_returncode": stack.returncode, "imu_noise": imu_noise}
    (out / "peer.json").write_text(json.dumps(peer, indent=2))
    cmd = [_bin("fsa"), "analyze", str(out / "flightstack.tlog"), "--scenario", str(sc.path), "--out", str(out / "fsa"),
           "--quiet"]
    if fault is not None:
        cmd += ["--fault-time", str(fault[2])]
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    peer["truth"] = summary(out, scenario)
    (out / "peer.json").write_text(json.dumps(peer, indent=2))
    return peer


def PeerVehicle_late(vehicle) -> int:
    return int(type(vehicle).late_answers)


def truth_euler_deg(q_xyzw: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi), deg, body FRD -> NED, of RotorPy's quaternions (body
    FLU -> world ENU, scalar last): R_ned_frd = C_ned_enu R_enu_flu C_flu_frd."""
    x, y, z, w = q_xyzw.T
    R = np.empty((len(w), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    C = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])       # ENU -> NED
    F = np.diag([1.0, -1.0, -1.0])                                           # FRD -> FLU
    Rn = C @ R @ F
    return np.degrees(np.column_stack([np.arctan2(Rn[:, 2, 1], Rn[:, 2, 2]), -np.arcsin(np.clip(Rn[:, 2, 0], -1, 1)),
                                       np.arctan2(Rn[:, 1, 0], Rn[:, 0, 0])]))


def summary(out: Path, scenario: str) -> dict:
    """From RotorPy's truth: the attitude RMS error (phi, theta, psi; deg) about the mission's
    commands from 1 s to the fault and from the fault on, the largest tilt, the final height, and
    whether it crashed (the scenario's crash tilt, or down on the floor)."""
    from flightstack.control.setpoints import SP_EULER, setpoints_on_grid
    from sitl.config import load_scenario
    sc = load_scenario(scenario)
    d = np.load(out / "rotorpy.npz")
    t, e = d["t_s"], truth_euler_deg(d["q_xyzw"])
    e_c = np.degrees(setpoints_on_grid(t, sc.data["commands"])[:, SP_EULER])
    err = e - e_c
    err[:, 2] = (err[:, 2] + 180.0) % 360.0 - 180.0
    tf = sc.data["faults"][0]["time_s"] if sc.data["faults"] else t[-1]
    tilt = np.degrees(np.arccos(np.clip(np.cos(np.radians(e[:, 0])) * np.cos(np.radians(e[:, 1])), -1, 1)))

    def rms(mask):
        return dict(zip(("phi", "theta", "psi"), np.sqrt(np.mean(err[mask] ** 2, axis=0)).round(3).tolist()))

    crash_tilt = sc.data["metrics"]["crash_tilt_deg"]
    return {"rms_error_before_fault_deg": rms((t >= 1.0) & (t < tf)), "rms_error_after_fault_deg": rms(t >= tf),
            "max_tilt_deg": float(tilt.max()), "final_height_m": float(d["x_enu_m"][-1, 2]),
            "crashed": bool(tilt.max() > crash_tilt or d["x_enu_m"][:, 2].min() < 0.05)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.rotorpy_px4", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="rotorpy_sihsim")
    p.add_argument("--out", default="runs/rotorpy_px4")
    p.add_argument("--port", type=int, default=4560)
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--no-imu-noise", action="store_true", help="a diagnosis: RotorPy's IMU without its noise")
    a = p.parse_args(argv)
    peer = fly(a.scenario, Path(a.out), a.port, a.duration, imu_noise=not a.no_imu_noise)
    m = json.loads((Path(a.out) / "fsa" / "metrics.json").read_text())
    print(json.dumps(peer, indent=2))
    print("fsa:", {k: m.get(k) for k in ("rms_error_deg", "rms_error_post_fault_deg", "sliding_lost_s",
                                         "sliding_lost_post_fault_s", "rotor_saturated_s")})
    return 0


if __name__ == "__main__":
    sys.exit(main())
