"""Aggregate ``episodes.jsonl`` into ``summary.json``, ``leaderboard.md`` and ``leaderboard.csv``.

Recomputed from the stored episodes, sorted by seed, so a resumed run gives the same summary.
Groups are (agent, env_id, config_hash): means with 95 % bootstrap CIs, the driving score's IQM,
and an ``env_id: "all"`` row per agent (stratified bootstrap); with a ``paired`` reference
agent, every other agent's driving-score difference to it on the episodes both ran. Route rates
count the episodes with a route only (a record without the field, e.g. an older one, has none).
See docs/design/eval.md.
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..atomic import write_text
from . import stats
from .store import EpisodeStore, to_json_value

ALL = "all"
RATE_METRICS = {"success": "success_rate", "collision": "collision_rate",
                "at_fault_collision": "at_fault_collision_rate", "offroad": "offroad_rate",
                "route_completion": "route_completion_rate", "route_failure": "route_failure_rate"}
VALUE_METRICS = (
    "driving_score", "progress_m", "mean_speed", "speed_limit_ratio", "time_below_min_speed_s",
    "mean_abs_jerk", "max_abs_jerk", "max_abs_lateral_acceleration", "lane_changes_per_km",
    "min_ttc_s", "headway_violation_frac", "decision_latency_ms", "decision_latency_p95_ms",
    "score_progress", "score_ttc", "score_speed", "score_comfort", "return", "duration_s",
    "route_progress", "distance_to_goal_m",
)
TIMING_METRICS = ("decision_latency_ms", "decision_latency_p95_ms")
ROUTE_COLUMNS = ("route_completion_rate", "route_failure_rate")
_NONE = {"mean": None, "ci95": [None, None]}  # a metric a summary lacks
# (summary metric, column title) in the leaderboards; the first is the ranking key.
LEADERBOARD_COLUMNS = (
    ("driving_score", "Driving score"), ("driving_score_iqm", "Score IQM"),
    ("success_rate", "Success"), ("collision_rate", "Collision"),
    ("at_fault_collision_rate", "At-fault coll."), ("offroad_rate", "Off-road"),
    ("route_completion_rate", "Route compl."), ("route_failure_rate", "Route fail."),
    ("mean_speed", "Speed [m/s]"), ("progress_m", "Progress [m]"),
    ("mean_abs_jerk", "Mean abs jerk [m/s^3]"), ("lane_changes_per_km", "Lane ch./km"),
    ("min_ttc_s", "Min TTC [s]"), ("decision_latency_ms", "Latency [ms]"),
)


def _values(records: list[dict], key: str) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else float(r[key]) for r in records])


def _estimate(groups: list[np.ndarray], stat, combine: str, reps: int, seed: int) -> dict:
    mean = stats.point_estimate(groups, stat, combine)
    lo, hi = stats.stratified_bootstrap_ci(groups, stat, reps, seed, combine=combine)
    return {"mean": mean, "ci95": [lo, hi]}


def _group_metrics(groups: list[list[dict]], reps: int, seed: int) -> dict:
    """Metrics over one or several (stratified) groups of episode records."""
    combine = "mean" if len(groups) > 1 else "pool"
    out = {}
    for key, name in RATE_METRICS.items():
        out[name] = _estimate([_values(g, key) for g in groups], stats.mean_stat, combine, reps,
                              seed)
    for key in VALUE_METRICS:
        out[key] = _estimate([_values(g, key) for g in groups], stats.mean_stat, combine, reps,
                             seed)
    out["driving_score_iqm"] = _estimate([_values(g, "driving_score") for g in groups],
                                         stats.iqm_stat, "pool", reps, seed)
    return out


def summarize(records: list[dict], reps: int = stats.DEFAULT_REPS,
              seed: int = stats.DEFAULT_SEED) -> dict:
    """The ``summary.json`` content for these episode records."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in records:
        groups[(r["agent"], r["env_id"], r["config_hash"])].append(r)
    results = []
    by_agent: dict[str, list[list[dict]]] = defaultdict(list)
    for (agent, env_id, chash), recs in sorted(groups.items()):
        recs = sorted(recs, key=lambda r: int(r["seed"]))
        by_agent[agent].append(recs)
        results.append({"agent": agent, "env_id": env_id, "config_hash": chash,
                        "config": recs[0].get("config", {}), "episodes": len(recs),
                        "seeds": [int(r["seed"]) for r in recs],
                        "metrics": _group_metrics([recs], reps, seed)})
    for agent, agent_groups in sorted(by_agent.items()):
        if len(agent_groups) > 1:
            results.append({"agent": agent, "env_id": ALL, "config_hash": "",
                            "scenarios": len(agent_groups),
                            "episodes": sum(len(g) for g in agent_groups),
                            "metrics": _group_metrics(agent_groups, reps, seed)})
    versions = sorted({str(r.get("package_version")) for r in records})
    return to_json_value({"results": results, "package_versions": versions,
                          "bootstrap": {"reps": reps, "seed": seed, "confidence": 0.95,
                                        "method": "percentile"}})


def paired_differences(records: list[dict], reference: str, reps: int = stats.DEFAULT_REPS,
                       seed: int = stats.DEFAULT_SEED) -> dict:
    """Each other agent's driving score minus ``reference``'s on the episodes both ran (same
    scenario, config and seed): per scenario the mean difference with its 95 % bootstrap CI
    over those seeds, and over the scenarios (each weighing the same, stratified) as
    ``env_id: "all"``. A CI that excludes 0 separates the two agents on these seeds."""
    scores: dict[tuple, dict[int, float]] = defaultdict(dict)
    for r in records:
        scores[(r["agent"], r["env_id"], r["config_hash"])][int(r["seed"])] = float(
            r["driving_score"])
    agents = sorted({agent for agent, _, _ in scores})
    if reference not in agents:
        raise ValueError(f"paired reference agent {reference!r} has no episodes here; "
                         f"agents: {', '.join(agents)}")
    results = []
    for agent in agents:
        if agent == reference:
            continue
        groups = []
        for key in sorted(k for k in scores if k[0] == agent):
            ref = scores.get((reference, *key[1:]), {})
            seeds = sorted(set(scores[key]) & set(ref))
            if not seeds:
                continue
            diff = np.array([scores[key][s] - ref[s] for s in seeds])
            groups.append(diff)
            results.append({"agent": agent, "env_id": key[1], "config_hash": key[2],
                            "pairs": len(seeds),
                            "driving_score_diff": _estimate([diff], stats.mean_stat, "pool",
                                                            reps, seed)})
        if len(groups) > 1:
            results.append({"agent": agent, "env_id": ALL, "config_hash": "",
                            "pairs": sum(len(g) for g in groups),
                            "driving_score_diff": _estimate(groups, stats.mean_stat, "mean",
                                                            reps, seed)})
    return to_json_value({"reference": reference, "metric": "driving_score",
                          "results": results})


def _paired_markdown(paired: dict) -> list[str]:
    ref = paired["reference"]
    lines = [f"## Paired differences to {ref}", "",
             f"Driving score of each agent minus {ref}'s on the same episodes (scenario, config "
             "and seed): mean [95 % bootstrap CI]; a CI that excludes 0 separates the two.", "",
             "| Agent | Scenario | Pairs | Driving score difference |", "|---|---|---:|---:|"]
    rows = sorted(paired["results"], key=lambda r: (r["env_id"] != ALL, r["env_id"],
                                                    r["agent"]))
    for r in rows:
        m = r["driving_score_diff"]
        lines.append(f"| {r['agent']} | {r['env_id']} | {r['pairs']} | {_fmt(m['mean'])} "
                     f"[{_fmt(m['ci95'][0])}, {_fmt(m['ci95'][1])}] |")
    return lines + [""]


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    a = abs(v)
    return f"{v:.3f}" if a < 10 else (f"{v:.1f}" if a < 1000 else f"{v:.0f}")


def _tables(summary: dict) -> list[tuple[str, list[dict]]]:
    """(title, rows ranked by driving score) for the overall table, then each scenario."""
    by_scenario: dict[tuple, list[dict]] = defaultdict(list)
    for r in summary["results"]:
        by_scenario[(r["env_id"] != ALL, r["env_id"], r["config_hash"])].append(r)
    tables = []
    for (_, env_id, _), rows in sorted(by_scenario.items()):
        rows = sorted(rows, key=lambda r: (-(r["metrics"]["driving_score"]["mean"] or 0.0),
                                           r["agent"]))
        if env_id == ALL:
            title = "Overall (mean over scenarios)"
        else:
            cfg = rows[0].get("config") or {}
            title = env_id + (f" (config {json.dumps(cfg, sort_keys=True)})" if cfg else "")
        tables.append((title, rows))
    return tables


def _columns(rows: list[dict]) -> list[tuple[str, str]]:
    """``LEADERBOARD_COLUMNS`` less the route columns when no row has a route episode."""
    routed = any(r["metrics"].get(name, {}).get("mean") is not None for r in rows
                 for name in ROUTE_COLUMNS)
    return [c for c in LEADERBOARD_COLUMNS if routed or c[0] not in ROUTE_COLUMNS]


def leaderboard_markdown(summary: dict) -> str:
    """Markdown tables: agents ranked by mean driving score; each cell ``mean [lo, hi]``. The
    route columns appear in the tables that have episodes with a route."""
    lines = ["# Leaderboard", "",
             "Agents ranked by mean driving score (see `epsilon_gym.eval.metrics`). Each cell: "
             "mean [95 % bootstrap CI]. Rates are fractions of episodes (route rates: of the "
             "episodes with a route).", ""]
    for title, rows in _tables(summary):
        columns = _columns(rows)
        lines += [f"## {title}", "",
                  "| Rank | Agent | " + " | ".join(t for _, t in columns) + " | Episodes |",
                  "|---:|---|" + "---:|" * (len(columns) + 1)]
        for rank, r in enumerate(rows, 1):
            cells = []
            for name, _ in columns:
                m = r["metrics"][name]
                cells.append(f"{_fmt(m['mean'])} [{_fmt(m['ci95'][0])}, {_fmt(m['ci95'][1])}]")
            lines.append(f"| {rank} | {r['agent']} | " + " | ".join(cells)
                         + f" | {r['episodes']} |")
        lines.append("")
    if summary.get("paired"):
        lines += _paired_markdown(summary["paired"])
    return "\n".join(lines)


def leaderboard_csv(summary: dict) -> str:
    """One row per (scenario, agent), ranked; columns ``<metric>``, ``<metric>_lo``, ``_hi``."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header = ["scenario", "rank", "agent", "config_hash", "episodes"]
    for name, _ in LEADERBOARD_COLUMNS:
        header += [name, f"{name}_lo", f"{name}_hi"]
    writer.writerow(header)
    for _, rows in _tables(summary):
        for rank, r in enumerate(rows, 1):
            row = [r["env_id"], rank, r["agent"], r["config_hash"], r["episodes"]]
            for name, _ in LEADERBOARD_COLUMNS:
                m = r["metrics"].get(name, _NONE)
                row += ["" if v is None else repr(float(v)) for v in (m["mean"], *m["ci95"])]
            writer.writerow(row)
    return buf.getvalue()


def write_reports(out_dir: str | Path, reps: int = stats.DEFAULT_REPS,
                  seed: int = stats.DEFAULT_SEED, plots: bool = True,
                  paired: str | None = None) -> dict:
    """Recompute and write summary.json, leaderboard.md/.csv (and PNG plots) from
    ``out_dir/episodes.jsonl``; with ``paired`` (an agent name) also every other agent's
    paired difference to it (``paired_differences``). Returns the summary."""
    out = Path(out_dir)
    records = EpisodeStore(out).load()
    if not records:
        raise ValueError(f"no episodes in {out / 'episodes.jsonl'}")
    summary = summarize(records, reps, seed)
    if paired is not None:
        summary["paired"] = paired_differences(records, paired, reps, seed)
    write_text(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    write_text(out / "leaderboard.md", leaderboard_markdown(summary))
    write_text(out / "leaderboard.csv", leaderboard_csv(summary))
    if plots:
        from .plots import write_plots

        write_plots(summary, out)
    return summary
