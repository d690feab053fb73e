"""Plots and the results table for ``epsilon_gym.bench.train_highway`` (reads
ROOT/eval_*/summary.json, the BC/DAgger sidecars and histories, PPO checkpoints and training
episode logs)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ENV = "epsilon_gym/Highway-v0"


def read_timings(root: Path) -> dict:
    """ROOT/timings.json (stage -> wall seconds), or ``{}`` before the first stage."""
    path = Path(root) / "timings.json"
    return json.loads(path.read_text()) if path.exists() else {}


def _summary(path: Path) -> dict[str, dict]:
    if not path.is_file():
        return {}
    return {r["agent"]: r["metrics"] for r in json.loads(path.read_text())["results"]
            if r["env_id"] == ENV}


def _m(metrics: dict, key: str) -> tuple[float, float, float]:
    v = metrics[key]
    return v["mean"], v["ci95"][0], v["ci95"][1]


def _errorbar(ax, xs, rows, key, **kw):
    vals = np.array([_m(r, key) for r in rows])
    if not len(vals):
        return
    ax.errorbar(xs, vals[:, 0], yerr=[vals[:, 0] - vals[:, 1], vals[:, 2] - vals[:, 0]],
                capsize=3, marker="o", **kw)


def _refs(ax, refs: dict, key: str) -> None:
    styles = [("k", "--"), ("g", ":"), ("r", "-."), ("gray", (0, (1, 3))), ("brown", ":")]
    for (name, metrics), (color, ls) in zip(refs.items(), styles, strict=False):
        if metrics:
            ax.axhline(_m(metrics, key)[0], ls=ls, color=color, lw=1, label=name)


def imitation_points(root: Path, curves: dict) -> tuple[list, list]:
    bc, dagger = [], []
    for side in sorted((root / "bc").glob("n*/model.json")):
        meta = json.loads(side.read_text())
        agent = f"sb3:{side.with_suffix('.zip')}"
        if agent in curves:
            bc.append((meta["expert_labels"], meta["episodes"], curves[agent]))
    hist_path = root / "dagger" / "dagger" / "history.json"
    if hist_path.is_file():
        for h in json.loads(hist_path.read_text()):
            agent = f"sb3:{h['model']}"
            if agent in curves:
                dagger.append((h["expert_labels"], h["round"], curves[agent]))
    return sorted(bc, key=lambda t: t[0]), sorted(dagger, key=lambda t: t[0])


def ppo_points(root: Path, run: str, curves: dict) -> list:
    pts = []
    for ck in (root / run / "checkpoints").glob("model_*_steps.zip"):
        agent = f"sb3:{ck}"
        if agent in curves:
            pts.append((int(re.search(r"model_(\d+)_steps", ck.name).group(1)), curves[agent]))
    return sorted(pts)


def _training_log(root: Path, run: str, window: int = 100):
    path = root / run / "episodes.jsonl"
    if not path.is_file():
        return None
    rows = [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]
    if len(rows) < window:
        return None
    steps = np.array([r["timesteps"] for r in rows])
    succ = np.convolve([r["success"] for r in rows], np.ones(window) / window, mode="valid")
    ret = np.convolve([r["return"] for r in rows], np.ones(window) / window, mode="valid")
    return steps[window - 1:], succ, ret


def make_all(root: Path, expert: str, main_agents: dict[str, str], docs: Path, tag: str,
             title: str = "") -> dict:
    """Write docs/training_<tag>_imitation.png, docs/training_<tag>_rl.png (when there are RL
    checkpoints) and ROOT/results.{json,md}."""
    main = _summary(root / "eval_main" / "summary.json")
    curves = _summary(root / "eval_curves" / "summary.json")
    refs = {f"{expert} (expert)": main.get(expert)}
    refs.update({name: main.get(spec) for name, spec in main_agents.items()
                 if not spec.startswith("sb3:") and spec != expert})
    docs.mkdir(parents=True, exist_ok=True)

    bc, dagger = imitation_points(root, curves)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, label in ((axes[0], "success_rate", "success rate"),
                           (axes[1], "driving_score", "driving score")):
        _errorbar(ax, [b[0] for b in bc], [b[2] for b in bc], key, label="BC (first N demos)",
                  color="tab:blue")
        _errorbar(ax, [d[0] for d in dagger], [d[2] for d in dagger], key,
                  label="DAgger (rounds 0, 1, ...)", color="tab:orange")
        for lab, ep, _ in bc:
            ax.annotate(f"{ep} ep", (lab, _m(_, key)[0]), fontsize=7, xytext=(3, -10),
                        textcoords="offset points")
        _refs(ax, refs, key)
        ax.set_xscale("log")
        ax.set_xlabel("expert labels (states; one 30 s episode = 60)")
        ax.set_ylabel(f"{label} (Highway-v0, seeds 1000-1049)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"{title}Imitation of {expert}: BC vs DAgger at equal expert labels "
                 "(mean, 95 % bootstrap CI)")
    fig.tight_layout()
    fig.savefig(docs / f"training_{tag}_imitation.png", dpi=120)
    plt.close(fig)

    if ppo_points(root, "ppo", curves) or ppo_points(root, "bc_ppo", curves):
        _rl_figure(root, curves, refs, docs / f"training_{tag}_rl.png", title)
    results = _table(root, expert, main_agents, main, bc, dagger)
    from ..atomic import write_json, write_text

    write_json(root / "results.json", results, indent=2)
    write_text(root / "results.md", results["table"])
    print(results["table"])
    return results


def _rl_figure(root: Path, curves: dict, refs: dict, path: Path, title: str) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for run, name, color in (("ppo", "PPO from reward", "tab:blue"),
                             ("bc_ppo", "BC -> PPO", "tab:purple")):
        pts = ppo_points(root, run, curves)
        for ax, key in ((axes[0], "driving_score"), (axes[1], "success_rate")):
            _errorbar(ax, [p[0] for p in pts], [p[1] for p in pts], key,
                      label=f"{name} (dev seeds)", color=color)
        log = _training_log(root, run)
        if log is not None:
            axes[1].plot(log[0], log[1], lw=0.8, alpha=0.6, color=color,
                         label=f"{name} (stochastic training episodes, mean of 100)")
    for ax, key, label in ((axes[0], "driving_score", "driving score"),
                           (axes[1], "success_rate", "success rate")):
        _refs(ax, refs, key)
        ax.set_xlabel("env steps (2 Hz decisions)")
        ax.set_ylabel(f"{label}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[1].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{title}RL on Highway-v0: dev-seed score of checkpoints vs training steps")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(metrics: dict, key: str, digits: int = 2) -> str:
    mean, lo, hi = _m(metrics, key)
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _table(root, expert, main_agents, main, bc, dagger) -> dict:
    from ..agents.sb3_agent import read_sidecar

    timings = read_timings(root)
    extra = {}
    for name, spec in main_agents.items():
        if not spec.startswith("sb3:"):
            continue
        side = read_sidecar(spec[4:])
        metrics_path = Path(spec[4:]).parent / "metrics.json"
        m = json.loads(metrics_path.read_text()) if metrics_path.exists() else {}
        extra[name] = {"labels": side.get("expert_labels"), "steps": side.get("timesteps"),
                       "wall": m.get("wall_time_s") or m.get("wall_time_s_this_session")}
    lines = ["| Agent | Success | Driving score | Collision | Mean speed [m/s] | Progress [m] | "
             "Lane ch./km | Expert labels | Env steps (RL) | Train wall [s] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    rows = {}
    for name, spec in main_agents.items():
        m = main.get(spec)
        if not m:
            continue
        e = extra.get(name, {})
        rows[name] = {"spec": spec, **{k: _m(m, k) for k in (
            "success_rate", "driving_score", "collision_rate", "mean_speed", "progress_m",
            "lane_changes_per_km")}, **e}
        lines.append(f"| {name} | {_fmt(m, 'success_rate')} | {_fmt(m, 'driving_score', 3)} | "
                     f"{_m(m, 'collision_rate')[0]:.2f} | {_m(m, 'mean_speed')[0]:.1f} | "
                     f"{_m(m, 'progress_m')[0]:.0f} | {_m(m, 'lane_changes_per_km')[0]:.2f} | "
                     f"{e.get('labels') or '-'} | {e.get('steps') or '-'} | "
                     f"{e.get('wall') or '-'} |")

    def points(runs: list) -> list:
        return [(lab, x, _m(m, "success_rate")[0], _m(m, "driving_score")[0])
                for lab, x, m in runs]

    curve = {"bc": points(bc), "dagger": points(dagger)}
    return {"table": "\n".join(lines) + "\n", "rows": rows, "curves": curve, "timings_s": timings}
