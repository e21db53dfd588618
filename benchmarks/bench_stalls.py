"""How long this machine takes the CPU away from a running process: the floor under any
real-time figure of the two-process mirror.

Run: ``python benchmarks/bench_stalls.py [--seconds 60]``. One busy loop per CPU (pinned, nothing
but ``time.perf_counter`` in the loop: no system call, no allocation), all at once; prints per
CPU the number of gaps between consecutive clock reads longer than 0.5, 1 and 2 ms, and the
longest. On an idle real-time-capable machine there are none; a gap longer than 1.5 loop periods
(2.9 ms at 512 Hz) makes a late tick of the plant or the stack whatever their code does.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time


def _probe(cpu: int, seconds: float, out) -> None:
    os.sched_setaffinity(0, {cpu})
    pc = time.perf_counter
    t_end = pc() + seconds
    last, gaps = pc(), []
    while True:
        now = pc()
        if now - last > 5e-4:
            gaps.append(now - last)
        last = now
        if now > t_end:
            break
    out.put((cpu, gaps))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    a = ap.parse_args()
    cpus = sorted(os.sched_getaffinity(0))
    q = mp.Queue()
    procs = [mp.Process(target=_probe, args=(c, a.seconds, q)) for c in cpus]
    for p in procs:
        p.start()
    res = dict(q.get() for _ in procs)
    for p in procs:
        p.join()
    for c in cpus:
        g = res[c]
        print(f"CPU {c}: {a.seconds:g} s busy loop: gaps > 0.5 ms {len(g)}, > 1 ms {sum(x > 1e-3 for x in g)}, "
              f"> 2 ms {sum(x > 2e-3 for x in g)}, longest {1e3 * max(g, default=0.0):.2f} ms")


if __name__ == "__main__":
    main()
