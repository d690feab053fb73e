"""SSC: spatio-temporal semantic corridor motion planner (s-d-t grid, cubes, Bézier QP on OSQP)."""

from .planner import SscConfig, SscFailure, SscPlanner, SscResult, SscTimings

__all__ = ["SscConfig", "SscFailure", "SscPlanner", "SscResult", "SscTimings"]
