"""The edges every process of the project shares: addresses on the command line, start-up errors
as one line, files written whole, and the set-up of a process that runs a fixed-rate loop."""
from __future__ import annotations

import gc
import os
import signal
import socket
import sys
from contextlib import contextmanager

__all__ = ["LOG_EPOCH_UNIX_S", "LOOP_SWITCH_INTERVAL_S", "parse_address", "local_address_to", "start_or_report",
           "write_text_atomic", "write_or_say", "console", "loop_process", "pin_to_cpu"]

LOG_EPOCH_UNIX_S = 1.7e9
"""Lockstep tlog stamps are this epoch (s since 1970) plus simulated time: the same flight gives
the same log."""

LOOP_SWITCH_INTERVAL_S = 2e-4
"""A loop process's interpreter switch interval, s (Python's default is 5 ms): a helper thread
(the parameter writer) that holds the interpreter gives it back to the loop within this long."""


def parse_address(text: str, what: str, allow_any_port: bool = False) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port); raises ValueError naming ``what`` on a malformed address.
    ``allow_any_port``: port 0 (bind any free port) is accepted."""
    host, sep, port = text.rpartition(":")
    lo = 0 if allow_any_port else 1
    if not sep or not port.isdigit() or not lo <= int(port) < 65536:
        raise ValueError(f"{what}: expected HOST:PORT with a port in {lo}..65535, got {text!r}")
    return host or "127.0.0.1", int(port)


def local_address_to(peer: tuple[str, int], what: str, source: str | None = None) -> str:
    """The address of this host's interface that reaches ``peer`` (host, port): the source
    address the routing table gives a datagram to it (127.0.0.1 for a peer on the loopback; no
    datagram is sent), or ``source`` (an address of this host) if a datagram from it reaches
    ``peer`` (a loopback address does not reach another host). Raises ValueError naming ``what``
    when no route leads there (OSError if ``source`` is not an address of this host)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        if source is not None:
            s.bind((source, 0))
        try:
            s.connect(peer)
        except OSError as exc:
            raise ValueError(f"{what} {peer[0]}:{peer[1]}: no route to it ({exc.strerror})") from None
        return s.getsockname()[0]


def start_or_report(prog: str, bind_text, make):
    """``make()`` (a process object that loads parameter files and binds a socket), or None
    after one line on stderr saying what was wrong: a refused file, key or option (ParamError is a
    ValueError), or a ``--bind`` address that cannot be bound. No traceback for user mistakes."""
    try:
        return make()
    except ValueError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
    except OSError as exc:
        print(f"{prog}: error: --bind {bind_text}: {exc.strerror}", file=sys.stderr)
    return None


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` beside ``path`` and rename it into place: a reader (or a process killed
    while writing) never sees half a file."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    try:
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:              # a full disk, a signal: no half file, no file left aside
        _unlink_quietly(tmp)
        raise


def _unlink_quietly(path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def console(text: str, stdout: bool = False) -> None:
    """One line on stderr (or stdout) that never raises: a console on a full disk (``sitl fly``
    keeps each child's output in a file beside its logs) must not take the flight down. A
    stream that failed is replaced by the null device (so that the interpreter's own flush at
    exit does not fail either)."""
    name = "stdout" if stdout else "stderr"
    try:
        print(text, file=getattr(sys, name), flush=True)
    except (OSError, ValueError):
        setattr(sys, name, open(os.devnull, "w"))


def write_or_say(prog: str, what, write) -> bool:
    """``write()`` (one of a process's final files: stats, history); on an OSError (a full or
    failing disk) one line on stderr naming the file instead of a traceback, and False, so that
    the process writes what else it can and ends cleanly."""
    try:
        write()
        return True
    except OSError as exc:
        console(f"{prog}: cannot write {what}: {exc.strerror or exc}")
        return False


@contextmanager
def loop_process(on_signal):
    """While inside: SIGINT and SIGTERM call ``on_signal(name)`` (the loop then stops at its next
    check, so whatever it recorded is written) and the garbage collector is off, its objects
    frozen (no collector pause in a tick: the loops make no reference cycles, reference counting
    frees), and a helper thread yields the interpreter to the loop within
    :data:`LOOP_SWITCH_INTERVAL_S`. Whatever the block does on its way out (writing logs) runs before the default
    handlers are back."""
    def handler(signum, frame):
        on_signal(signal.Signals(signum).name)
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    old_interval = sys.getswitchinterval()
    sys.setswitchinterval(LOOP_SWITCH_INTERVAL_S)
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        sys.setswitchinterval(old_interval)
        gc.enable()
        for s, h in old.items():
            signal.signal(s, h)


def pin_to_cpu(cpu: int, what: str) -> None:
    """Run this process on CPU ``cpu`` only (``--cpu``): a real-time loop that polls should not
    share a core with the other process of the pair, whose wake-up it would delay. Raises
    ValueError naming ``what`` if the CPU does not exist or pinning is not supported here."""
    if not hasattr(os, "sched_setaffinity"):
        raise ValueError(f"{what}: pinning to a CPU is not supported on this system")
    try:
        os.sched_setaffinity(0, {cpu})
    except (OSError, ValueError):
        raise ValueError(f"{what}: expected one of the CPUs {sorted(os.sched_getaffinity(0))}, got {cpu}") from None
