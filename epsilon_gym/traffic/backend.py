"""Which implementation runs the traffic tick: numba-compiled kernels (the default when numba
imports) or the numpy reference (``EPSILON_GYM_JIT=0``, or ``numpy_reference()`` in tests).
Both compute the same model; docs/design/traffic.md, "Compiled tick", states how closely."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

try:
    import numba  # noqa: F401

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is a dependency; the numpy path stays usable
    HAVE_NUMBA = False

_JIT = [HAVE_NUMBA and os.environ.get("EPSILON_GYM_JIT", "1") != "0"]


def jit_enabled() -> bool:
    """Whether the traffic tick runs the numba kernels."""
    return _JIT[0]


def set_jit(enabled: bool) -> None:
    """Select the numba kernels (True) or the numpy reference (False) for this process."""
    if enabled and not HAVE_NUMBA:
        raise ValueError("set_jit(True) is invalid: numba is not installed "
                         "(pip install numba, or keep the numpy reference with False)")
    _JIT[0] = bool(enabled)


@contextmanager
def numpy_reference() -> Iterator[None]:
    """Run the enclosed block on the numpy reference path, then restore the previous choice."""
    previous = _JIT[0]
    _JIT[0] = False
    try:
        yield
    finally:
        _JIT[0] = previous
