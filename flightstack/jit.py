"""Calling numba kernels from a fixed-rate loop without the dispatcher's per-call type resolution.

A numba dispatcher works out the numba type of every argument on every call; for the
controller's parameter and state tuples (two dozen arrays) that costs more than the kernel
itself. A loop that always passes the same types can call the compiled entry point of that one
signature directly: :func:`bound_kernel` resolves it once from example arguments.
"""
from __future__ import annotations

from numba import typeof

__all__ = ["bound_kernel"]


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
