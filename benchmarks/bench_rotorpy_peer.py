"""The plant against RotorPy 3: the largest differences per state and airframe over 2 s.

The sequence and the frame map of ``tests/test_aero_physics.py`` (trim, then a step and a doublet
on each rotor; with and without wind), flown with the plant as RotorPy models it (physics
aerodynamics, no rotor gyroscopic moment or spin-up torque) and with the plant's defaults (both on),
which RotorPy lacks: the second table is what those two terms add. Run:

    .venv/bin/python benchmarks/bench_rotorpy_peer.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_aero_physics import WIND_NED, fly_both  # noqa: E402


def main() -> None:
    for gyroscopic in (False, True):
        terms = "gyroscopic moment and spin-up torque on (the plant's default)" if gyroscopic else \
            "as RotorPy models it (gyroscopic moment and spin-up torque off)"
        print(f"\nplant {terms}")
        print("| airframe | wind | attitude [deg] | rates [rad/s] | position [mm] |")
        print("|---|---|---|---|---|")
        for name in ("hummingbird", "crazyflie2"):
            for wind in (False, True):
                worst, _ = fly_both(name, WIND_NED if wind else np.zeros(3), gyroscopic=gyroscopic)
                print(f"| {name} | {'3, -2, 0.5 m/s NED' if wind else 'none'} | {worst[0]:.3g} | {worst[1]:.3g} | "
                      f"{1e3 * worst[2]:.3g} |")


if __name__ == "__main__":
    main()
