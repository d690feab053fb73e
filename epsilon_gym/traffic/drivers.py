"""Driver styles: IDM / MOBIL parameter sets for timid, normal and aggressive drivers.

Values follow Sunberg, Ho & Kochenderfer (ACC 2017, Table I) with two deliberate changes; the
sources and the changes are in docs/design/traffic.md.
"""

from __future__ import annotations

STYLES: dict[str, dict[str, float | tuple[float, float]]] = {
    "timid": dict(
        v0_factor=(0.70, 0.82), a=1.0, b=1.0, T=1.8, s0=4.0, delta=4.0, politeness=1.0,
        b_safe=1.0, lc_threshold=0.2, lookahead_time=1.8,
    ),
    "normal": dict(
        v0_factor=(0.80, 0.95), a=1.4, b=2.0, T=1.5, s0=2.0, delta=4.0, politeness=0.5,
        b_safe=2.0, lc_threshold=0.1, lookahead_time=1.5,
    ),
    "aggressive": dict(
        v0_factor=(0.92, 1.08), a=2.0, b=3.0, T=1.0, s0=1.0, delta=4.0, politeness=0.0,
        b_safe=3.0, lc_threshold=0.0, lookahead_time=1.1,
    ),
}
STYLE_NAMES = tuple(STYLES)

# What the planner assumes about a driver it cannot identify (EPSILON's `sim.agent` IDM block
# with the "normal" style's T and s0; docs/design/traffic.md).
PLANNER_DEFAULT_AGENT = dict(a=2.0, b=1.67, T=1.0, s0=2.0, delta=4.0, lookahead_time=1.5)

# Overrides on a drawn style for the route scenarios' heavy vehicles (lengths and desired speeds
# are drawn per scenario) and assertive drivers (no courtesy, short headway; docs/design/envs.md).
TRUCK = dict(width=2.5, a=1.0, b=2.0, T=1.5, s0=3.0, politeness=0.5, lc_threshold=1.0,
             b_safe=1.5, lookahead_time=2.0)
ASSERTIVE = dict(T=0.8, s0=1.5, politeness=0.0, lc_threshold=0.0, b_safe=3.0)
ASSERTIVE_STYLE = "aggressive"  # the style an assertive driver is reported as (oracle only)
