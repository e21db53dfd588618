"""numba kernels: where their compiled code is kept, and how a fixed-rate loop calls them.

- **The cache.** numba keeps a kernel's compiled code (``cache=True``) and reuses it while the
  file that defines the kernel is unchanged; it does not look at the files of the kernels it
  calls, so after an edit there a cached caller would go on running the old callee.
  :func:`use_source_keyed_cache` (run when ``flightstack`` is imported) keeps the cache in a
  folder named for a hash of every source file of ``flightstack``, ``sitl`` and ``tools``
  (``.numba_cache/<hash>`` beside the packages), so any change of the sources starts a fresh
  cache and older ones are removed. A ``NUMBA_CACHE_DIR`` set by the user is left alone.
- **Calls without type resolution.** A numba dispatcher works out the numba type of every
  argument on every call; for the controller's parameter and state tuples (two dozen arrays)
  that costs more than the kernel itself. A loop that always passes the same types can call the
  compiled entry point of that one signature directly: :func:`bound_kernel` resolves it once
  from example arguments.
"""
from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numba
from numba import typeof

__all__ = ["bound_kernel", "source_key", "use_source_keyed_cache", "CACHE_PACKAGES"]

CACHE_PACKAGES = ("flightstack", "sitl", "tools")     #: the packages whose sources key the cache


def source_key(root: Path) -> str:
    """A hash (16 hex digits) of the path and bytes of every ``.py`` file of the
    :data:`CACHE_PACKAGES` under ``root``."""
    digest = hashlib.sha1()
    for pkg in CACHE_PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            digest.update(f.relative_to(root).as_posix().encode())
            digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


def use_source_keyed_cache() -> Path | None:
    """Point numba's cache at ``.numba_cache/<hash of the sources>`` beside the packages (see
    the module docstring) and remove the folders of other hashes; returns the folder, or None
    when ``NUMBA_CACHE_DIR`` was set by the user."""
    if os.environ.get("NUMBA_CACHE_DIR") and not os.environ.get("FLIGHTSTACK_NUMBA_CACHE"):
        return None
    root = Path(__file__).resolve().parent.parent
    base = root / ".numba_cache"
    folder = base / source_key(root)
    if base.is_dir():
        for old in base.iterdir():
            if old != folder:
                shutil.rmtree(old, ignore_errors=True)
    numba.config.CACHE_DIR = str(folder)
    os.environ["NUMBA_CACHE_DIR"] = str(folder)          # the same for the processes we start
    os.environ["FLIGHTSTACK_NUMBA_CACHE"] = str(folder)  # (ours, not the user's)
    return folder


def bound_kernel(dispatcher, *example_args):
    """The compiled entry point of ``dispatcher`` for the types of ``example_args``.

    Compiles (or loads from cache) that signature if needed. The returned callable takes
    arguments of exactly those types (arrays of the same dtype, layout and dimension; tuples of
    the same element types); it does not check them. Falls back to the dispatcher itself if numba
    offers no entry point.
    """
    sig = tuple(typeof(a) for a in example_args)
    dispatcher.compile(sig)
    cres = dispatcher.overloads.get(sig)
    return getattr(cres, "entry_point", None) or dispatcher
