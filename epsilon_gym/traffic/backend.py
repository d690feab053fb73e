"""Which implementation runs the traffic tick: numba-compiled kernels (the default) or the
numpy reference (``EPSILON_GYM_JIT=0``, or ``use_jit(False)`` / ``numpy_reference()`` in tests).
Both compute the same model; docs/design/traffic.md, "Compiled tick", states how closely."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

_JIT = [os.environ.get("EPSILON_GYM_JIT", "1") != "0"]


def jit_enabled() -> bool:
    """Whether the traffic tick runs the numba kernels."""
    return _JIT[0]


def set_jit(enabled: bool) -> None:
    """Select the numba kernels (True) or the numpy reference (False) for this process."""
    _JIT[0] = bool(enabled)


@contextmanager
def use_jit(enabled: bool) -> Iterator[None]:
    """Run the enclosed block on the kernels (True) or the numpy reference (False), then
    restore the previous choice."""
    previous = _JIT[0]
    _JIT[0] = bool(enabled)
    try:
        yield
    finally:
        _JIT[0] = previous


def numpy_reference():
    """``use_jit(False)``: the enclosed block runs on the numpy reference."""
    return use_jit(False)
