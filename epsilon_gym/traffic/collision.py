"""Collision checks between oriented boxes (separating-axis test), vectorised."""

from __future__ import annotations

import numpy as np


def boxes_overlap(xa, ya, ha, la, wa, xb, yb, hb, lb, wb, margin: float = 0.0) -> np.ndarray:
    """True where box a (centre, heading [rad], length, width [m]) overlaps box b.

    Broadcasts over any shape. ``margin`` [m] inflates both boxes' length and width.
    """
    la, wa, lb, wb = la + margin, wa + margin, lb + margin, wb + margin
    dx, dy = xb - xa, yb - ya
    ca, sa, cb, sb = np.cos(ha), np.sin(ha), np.cos(hb), np.sin(hb)
    if ca.shape != cb.shape:
        ca, sa, cb, sb = np.broadcast_arrays(ca, sa, cb, sb)
    # the four candidate separating axes (each box's length and width directions) at once
    nd = max(np.ndim(v) for v in (dx, dy, la, wa, lb, wb, ca))
    axes = (4,) + (1,) * (nd - np.ndim(ca)) + np.shape(ca)  # leading axis: the four axes
    ux = np.stack([ca, -sa, cb, -sb]).reshape(axes)
    uy = np.stack([sa, ca, sb, cb]).reshape(axes)
    dist = np.abs(dx * ux + dy * uy)
    ra = 0.5 * la * np.abs(ca * ux + sa * uy) + 0.5 * wa * np.abs(-sa * ux + ca * uy)
    rb = 0.5 * lb * np.abs(cb * ux + sb * uy) + 0.5 * wb * np.abs(-sb * ux + cb * uy)
    return (dist < ra + rb).all(axis=0)
