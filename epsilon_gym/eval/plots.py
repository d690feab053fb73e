"""PNG plots of a summary (matplotlib, Agg backend), written atomically into the output folder.

* ``metrics_bars.png``: one panel per key metric (route rates too when some episode has a
  route), grouped bars (scenario x agent) with 95 % CIs.
* ``speed_vs_safety.png``: mean speed against collision rate per agent and scenario, with CIs.
"""

from __future__ import annotations

import io
from pathlib import Path

from ..atomic import write_bytes

BAR_METRICS = (
    ("driving_score", "driving score"), ("success_rate", "success rate"),
    ("collision_rate", "collision rate"), ("at_fault_collision_rate", "at-fault collision rate"),
    ("mean_speed", "mean speed [m/s]"), ("progress_m", "progress [m]"),
    ("mean_abs_jerk", "mean |jerk| [m/s^3]"), ("lane_changes_per_km", "lane changes per km"),
    ("min_ttc_s", "min TTC [s]"), ("decision_latency_ms", "decision latency [ms]"),
)
# Shown as well when some episode has a route.
ROUTE_BAR_METRICS = (("route_completion_rate", "route completion rate"),
                     ("route_failure_rate", "route failure rate"))


def _short(env_id: str) -> str:
    return env_id.split("/")[-1]


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    write_bytes(path, buf.getvalue())


def _err(m: dict) -> tuple[float, float]:
    mean, (lo, hi) = m["mean"], m["ci95"]
    if mean is None or lo is None or hi is None:
        return 0.0, 0.0
    return max(0.0, mean - lo), max(0.0, hi - mean)


def write_plots(summary: dict, out_dir: str | Path) -> list[Path]:
    """Write the plots of ``summary`` into ``out_dir``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    rows = [r for r in summary["results"] if r["env_id"] != "all"]
    agents = sorted({r["agent"] for r in rows})
    scenarios = sorted({(r["env_id"], r["config_hash"]) for r in rows})
    labels = [_short(e) if sum(s[0] == e for s in scenarios) == 1 else f"{_short(e)}:{h[:6]}"
              for e, h in scenarios]
    index = {(r["agent"], r["env_id"], r["config_hash"]): r for r in rows}
    colors = {a: plt.get_cmap("tab10")(i % 10) for i, a in enumerate(agents)}
    paths = []

    routed = any(r["metrics"].get(name, {}).get("mean") is not None for r in rows
                 for name, _ in ROUTE_BAR_METRICS)
    metrics = BAR_METRICS + (ROUTE_BAR_METRICS if routed else ())
    ncols = 2
    nrows = (len(metrics) + 1) // ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.0 * ncols, 2.6 * nrows), squeeze=False)
    width = 0.8 / max(1, len(agents))
    for ax, (name, title) in zip(axes.flat, metrics, strict=False):
        for j, agent in enumerate(agents):
            xs, ys, errs = [], [], ([], [])
            for i, scen in enumerate(scenarios):
                r = index.get((agent, *scen))
                if r is None or r["metrics"][name]["mean"] is None:
                    continue
                m = r["metrics"][name]
                xs.append(i + (j - (len(agents) - 1) / 2) * width)
                ys.append(m["mean"])
                lo, hi = _err(m)
                errs[0].append(lo)
                errs[1].append(hi)
            ax.bar(xs, ys, width, yerr=errs, capsize=2, color=colors[agent], label=agent)
        ax.set_title(title, fontsize=9)
        ax.set_xticks(range(len(scenarios)), labels, fontsize=8)
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(axis="y", alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    handles, names = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", ncol=min(6, len(agents)), fontsize=8,
               bbox_to_anchor=(0.5, 1.02))
    fig.suptitle("Per-metric means with 95 % bootstrap CIs", y=1.05, fontsize=10)
    fig.tight_layout()
    paths.append(out / "metrics_bars.png")
    _save(fig, paths[-1])
    plt.close(fig)

    markers = "osD^vP*Xh<>"
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for r in rows:
        speed, coll = r["metrics"]["mean_speed"], r["metrics"]["collision_rate"]
        if speed["mean"] is None or coll["mean"] is None:
            continue
        k = scenarios.index((r["env_id"], r["config_hash"]))
        ax.errorbar(speed["mean"], coll["mean"], xerr=[[v] for v in _err(speed)],
                    yerr=[[v] for v in _err(coll)], fmt=markers[k % len(markers)],
                    color=colors[r["agent"]], capsize=2, ms=7)
    for a in agents:
        ax.plot([], [], "o", color=colors[a], label=a)
    for k, lab in enumerate(labels):
        ax.plot([], [], markers[k % len(markers)], color="gray", label=lab)
    ax.set_xlabel("mean speed [m/s]")
    ax.set_ylabel("collision rate")
    ax.set_title("Speed vs safety (95 % bootstrap CIs)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    paths.append(out / "speed_vs_safety.png")
    _save(fig, paths[-1])
    plt.close(fig)
    return paths
