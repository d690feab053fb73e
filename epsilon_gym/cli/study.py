"""``epsilon-gym study``: learners against the expert (``train/study.py``). ``run`` trains a
plan's runs (resumable); ``report`` scores the final models, the expert and the baseline
(resumable) and writes the results and curves; ``table`` joins several studies' results.
See docs/training.md ("Study").

Examples::

    epsilon-gym study run epsilon_gym/train/plans/hard_routes.yml --out runs/study
    epsilon-gym study run PLAN.yml --out runs/study --resume     # continue, skip finished runs
    epsilon-gym study report runs/study --out docs/
    epsilon-gym study table runs/study runs/other --out docs/training_results.json
"""

from __future__ import annotations

import argparse
import io
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

RESULT_KEYS = ("method", "env_id", "action_type", "seeds", "env_steps", "expert_labels", "iqm",
               "iqm_ci95", "mean", "route_completion", "at_fault_collision_rate", "expert_score")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``study run`` / ``study report`` options to ``parser``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:" + __doc__.split("Examples::", 1)[1]
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    run = sub.add_parser("run", help="train every run of a plan, in order")
    run.add_argument("plan", metavar="PLAN.yml")
    run.add_argument("--out", required=True, metavar="DIR")
    run.add_argument("--resume", action="store_true",
                     help="continue the study in --out (finished runs are skipped)")
    run.add_argument("--workers", type=int, default=1,
                     help="runs trained at once, one process each (default: 1)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    rep = sub.add_parser("report", help="evaluate the final models; write results and curves")
    rep.add_argument("study", metavar="DIR", help="a folder written by `study run`")
    rep.add_argument("--out", default="docs", metavar="DIR",
                     help="where the results and PNGs go (default: docs)")
    rep.add_argument("--bootstrap-reps", type=int, default=2000, metavar="N")
    rep.add_argument("--workers", type=int, default=1,
                     help="parallel evaluation episodes (default: 1)")
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    tab = sub.add_parser("table", help="one results table (JSON + markdown) over several "
                                       "studies")
    tab.add_argument("studies", nargs="+", metavar="DIR", help="folders written by `study run`")
    tab.add_argument("--out", default="docs/training_results.json", metavar="FILE.json",
                     help="the JSON table; the markdown goes beside it "
                          "(default: docs/training_results.json)")
    tab.add_argument("--bootstrap-reps", type=int, default=2000, metavar="N")
    tab.add_argument("--workers", type=int, default=1,
                     help="parallel evaluation episodes (default: 1)")
    tab.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Run ``epsilon-gym study``; 0 on success."""
    from ..train.study import Plan, run_study

    try:
        if args.action == "run":
            plan = Plan.from_file(args.plan)
            check_seed_specs(plan)
            dirs = run_study(plan, args.out, resume=args.resume, progress=not args.no_progress,
                             workers=args.workers)
            print(f"{len(dirs)} runs finished in {args.out}; next: epsilon-gym study report "
                  f"{args.out} --out docs/")
        else:
            if args.bootstrap_reps < 1 or args.workers < 1:
                raise ValueError("--bootstrap-reps and --workers must be >= 1")
            if args.action == "table":
                paths = table(args.studies, args.out, args.bootstrap_reps,
                              not args.no_progress, args.workers)
            else:
                paths = report(args.study, args.out, args.bootstrap_reps,
                               not args.no_progress, args.workers)
            print("wrote " + ", ".join(str(p) for p in paths))
    except KeyboardInterrupt:
        print("\ninterrupted: rerun the same command (run: with --resume) to continue",
              file=sys.stderr)
        return 130
    return 0


def check_seed_specs(plan) -> None:
    """``ValueError`` naming the plan key if ``curve_seeds`` or ``eval_seeds`` does not parse."""
    from ..eval.suites import parse_seeds

    for key in ("curve_seeds", "eval_seeds"):
        try:
            parse_seeds(getattr(plan, key))
        except ValueError as exc:
            raise ValueError(f"plan: {key}: {exc}") from None


# ---- report --------------------------------------------------------------------------------
def _finished_runs(root: Path, plan) -> list:
    from ..train.study import run_finished

    runs = plan.runs()
    done = [r for r in runs if run_finished(plan, root, r)]
    if len(done) < len(runs):
        print(f"study report: {len(runs) - len(done)} of {len(runs)} runs are not finished "
              "and left out (finish them with `study run ... --resume`)", file=sys.stderr)
    if not done:
        raise ValueError(f"{root} holds no finished run; run `epsilon-gym study run` first")
    return done


def _agent(path: Path) -> str:
    return f"sb3:{path.resolve()}"


def _score_all(root: Path, plan, runs: list, seeds_spec: str, store_dir: str,
               progress: bool, learners: bool = True, workers: int = 1) -> dict:
    """Run (resumably, into ``root/<store_dir>``) every final model (``learners``), each
    group's expert and each env's baseline on ``seeds_spec``; return the records by
    (agent, env id, action type or None, seed)."""
    from ..eval.backends import LocalBackend
    from ..eval.runner import make_specs, run_specs
    from ..eval.store import EpisodeStore, record_key
    from ..eval.suites import parse_seeds
    from ..train.study import run_env_config

    seeds = parse_seeds(seeds_spec)
    want = []  # (agent, env id, action type, spec)
    for env_id, action in plan.groups():
        agents = [_agent(r.path(root) / "model.zip") for r in runs
                  if learners and (r.env_id, r.action_type) == (env_id, action)]
        cfg = run_env_config(plan, env_id, action)
        for spec in make_specs([*agents, plan.expert(action)], [(env_id, seeds, cfg)]):
            want.append((spec.agent, env_id, action, spec))
    for env_id, _ in plan.envs:
        for spec in make_specs([plan.baseline], [(env_id, seeds, dict(plan.env_config))]):
            want.append((spec.agent, env_id, None, spec))
    store = EpisodeStore(root / store_dir)
    run_specs([w[3] for w in want], store, LocalBackend(workers), progress)
    by_key = {record_key(r): r for r in store.load()}
    return {(a, e, act, spec.seed): by_key[spec.key] for a, e, act, spec in want}


def _value(rec: dict, key: str) -> float:
    v = rec.get(key)
    return float("nan") if v is None else float(v)


def _rate(recs: list[dict], key: str) -> float | None:
    vals = np.array([_value(r, key) for r in recs])
    return None if np.all(np.isnan(vals)) else float(np.nanmean(vals))


def _result_row(plan, group_runs: list, records: dict, seeds: list[int], reps: int,
                root: Path) -> dict:
    """One results row: IQM / mean over training seeds x eval episodes, rliable-style CI
    (episodes are the tasks, training seeds resampled within each)."""
    from ..eval.stats import iqm_stat, mean_stat, point_estimate, stratified_bootstrap_ci
    from ..train.study import read_done

    run = group_runs[0]
    recs = [[records[(_agent(r.path(root) / "model.zip"), r.env_id, r.action_type, s)]
             for s in seeds] for r in group_runs]
    scores = np.array([[rec["driving_score"] for rec in row] for row in recs], dtype=float)
    per_episode = list(scores.T)
    flat = [rec for row in recs for rec in row]
    expert = [records[(plan.expert(run.action_type), run.env_id, run.action_type, s)]
              for s in seeds]
    done = [read_done(r.path(root)) for r in group_runs]
    return {
        "method": run.method, "env_id": run.env_id, "action_type": run.action_type,
        "seeds": len(group_runs),
        "env_steps": int(round(np.mean([d["env_steps"] for d in done]))),
        "expert_labels": int(round(np.mean([d["expert_labels"] for d in done]))),
        "iqm": point_estimate(per_episode, iqm_stat, combine="pool"),
        "iqm_ci95": list(stratified_bootstrap_ci(per_episode, iqm_stat, reps, combine="pool")),
        "mean": point_estimate(per_episode, mean_stat, combine="pool"),
        "mean_ci95": list(stratified_bootstrap_ci(per_episode, mean_stat, reps, combine="pool")),
        "route_completion": _rate(flat, "route_completion"),
        "at_fault_collision_rate": _rate(flat, "at_fault_collision"),
        "expert_score": float(np.mean([rec["driving_score"] for rec in expert])),
        "train_wall_time_s": float(np.mean([d.get("train_wall_time_s") or 0.0 for d in done])),
    }


def results(root: Path, plan, runs: list, records: dict, reps: int) -> list[dict]:
    """Every (method, env, action type) row, with the markdown-only extras (``mean_ci95``,
    ``train_wall_time_s``)."""
    from ..eval.suites import parse_seeds

    seeds = parse_seeds(plan.eval_seeds)
    rows = []
    for env_id, action in plan.groups():
        for method in plan.methods:
            group = [r for r in runs if (r.method, r.env_id, r.action_type)
                     == (method, env_id, action)]
            if group:
                rows.append(_result_row(plan, group, records, seeds, reps, root))
    return rows


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}f}"


TABLE_NOTE = ("IQM and mean of the driving score over training seeds x episodes with 95 % "
              "stratified bootstrap CIs; expert: the expert's driving score on the same episodes.")


def markdown(plan, rows: list[dict]) -> str:
    """The results table (one row per method, env and action type)."""
    lines = [f"# Training study: {plan.name}", "",
             f"Eval seeds {plan.eval_seeds} per env; training seeds {list(plan.seeds)}. "
             + TABLE_NOTE, ""]
    return "\n".join(lines + _table_lines(rows)) + "\n"


def _table_lines(rows: list[dict], studies: list[str] | None = None) -> list[str]:
    """Markdown table lines of ``rows`` (with a first column naming each row's study)."""
    first = "| study " if studies else ""
    lines = [first + "| method | env | actions | seeds | IQM [95 % CI] | mean [95 % CI] | "
             "route completion | at-fault collisions | expert labels | env steps | "
             "train wall time [s] | expert |", "|" + "---|" * (12 + bool(studies))]
    for i, r in enumerate(rows):
        lo, hi = r["iqm_ci95"]
        mlo, mhi = r["mean_ci95"]
        lines.append(
            (f"| {studies[i]} " if studies else "")
            + f"| {r['method']} | {r['env_id'].split('/')[-1]} | {r['action_type']} | "
            f"{r['seeds']} | {_fmt(r['iqm'])} [{_fmt(lo)}, {_fmt(hi)}] | {_fmt(r['mean'])} "
            f"[{_fmt(mlo)}, {_fmt(mhi)}] | {_fmt(r['route_completion'], 2)} | "
            f"{_fmt(r['at_fault_collision_rate'], 2)} | {r['expert_labels']} | "
            f"{r['env_steps']} | {_fmt(r['train_wall_time_s'], 0)} | "
            f"{_fmt(r['expert_score'])} |")
    return lines


# ---- learning curves -----------------------------------------------------------------------
CURVE_METRICS = (("driving_score", "driving score"), ("route_completion", "route completion"))
AXES = (("expert_labels", "expert labels", ("bc", "dagger")),
        ("env_steps", "env steps", ("ppo", "bc+ppo")))


def curves(root: Path, run) -> list[tuple[float, float, float, float]]:
    """A finished run's curve: (env steps, expert labels, driving score, route completion) per
    point, the metrics averaged over the curve seeds. Of an agent scored under several
    fingerprints only the last one scored counts: an extended run's final ``model.zip`` was
    scored before, at fewer steps, under the same name."""
    from ..eval.store import EpisodeStore
    from ..train.study import CURVE_DIR, read_points

    out = run.path(root)
    recs = EpisodeStore(out / CURVE_DIR).load()
    latest = {r["agent"]: r.get("fingerprint", "") for r in recs}  # file order: last one wins
    rows = []
    for p in read_points(out):
        mine = [r for r in recs
                if r["agent"] == p.agent and r.get("fingerprint", "") == latest.get(p.agent)]
        if not mine:
            raise ValueError(f"{out}/{CURVE_DIR} has no episode of {p.agent}; rerun "
                             "`study run --resume`")
        rows.append((p.env_steps, p.expert_labels, _rate(mine, "driving_score"),
                     _rate(mine, "route_completion")))
    return rows


def _levels(plan, records: dict, env_id: str,
            action: str) -> list[tuple[str, tuple[float | None, float | None]]]:
    """(label, (driving score, route completion)) of the expert and the baseline on the curve
    seeds."""
    out = []
    for label, name, key_action in (("expert", plan.expert(action), action),
                                    ("baseline", plan.baseline, None)):
        recs = [r for (a, e, act, _), r in records.items()
                if (a, e, act) == (name, env_id, key_action)]
        out.append((f"{label} ({name})", (_rate(recs, "driving_score"),
                                          _rate(recs, "route_completion"))))
    return out


def plot_curves(root: Path, plan, runs: list, levels_records: dict, out: Path) -> list[Path]:
    """One PNG per (env, action type): driving score and route completion against expert
    labels (bc, dagger) and env steps (ppo, bc+ppo); mean over seeds, min-max band; the
    expert's and the baseline's levels as horizontal lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import write_bytes
    from ..train.study import short_env

    paths = []
    for env_id, action in plan.groups():
        axes_used = [a for a in AXES if any(m in plan.methods for m in a[2])]
        fig, grid = plt.subplots(len(axes_used), 2, figsize=(10, 3.4 * len(axes_used)),
                                 squeeze=False)
        levels = _levels(plan, levels_records, env_id, action)
        for row, (xkey, xlabel, methods) in zip(grid, axes_used, strict=True):
            for m in (m for m in methods if m in plan.methods):
                seed_curves = [curves(root, r) for r in runs
                               if (r.method, r.env_id, r.action_type) == (m, env_id, action)]
                if not seed_curves:
                    continue
                n = min(len(c) for c in seed_curves)
                arr = np.array([c[:n] for c in seed_curves], dtype=float)  # (seeds, n, 4)
                x = arr[:, :, 0 if xkey == "env_steps" else 1].mean(axis=0)
                for col, k in enumerate((2, 3)):
                    y = arr[:, :, k]
                    if np.all(np.isnan(y)):  # no route: no route completion
                        continue
                    ax = row[col]
                    ax.plot(x, np.nanmean(y, axis=0), marker="o", label=m)
                    ax.fill_between(x, np.nanmin(y, axis=0), np.nanmax(y, axis=0), alpha=0.2)
            for col, (_, ylabel) in enumerate(CURVE_METRICS):
                ax = row[col]
                for (name, vals), style in zip(levels, ("--", ":"), strict=True):
                    if vals[col] is not None:
                        ax.axhline(vals[col], linestyle=style, color="k", label=name)
                ax.set_xlabel(xlabel)
                ax.set_ylabel(ylabel)
                ax.set_ylim(-0.02, 1.02)
                if ax.get_legend_handles_labels()[0]:
                    ax.legend(fontsize=8)
                else:
                    ax.text(0.5, 0.5, "no route", ha="center", transform=ax.transAxes)
        fig.suptitle(f"{short_env(env_id)} ({action} actions): curve seeds {plan.curve_seeds}; "
                     "mean over training seeds, band min-max")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
        plt.close(fig)
        path = out / f"training_curves_{short_env(env_id)}_{action}.png"
        write_bytes(path, buf.getvalue())
        paths.append(path)
    return paths


def _study_rows(study_dir: str | Path, reps: int, progress: bool, workers: int):
    """(root, plan, finished runs, results rows) of the study in ``study_dir``, its final
    models, expert and baseline scored on the eval seeds first (resumably)."""
    from ..train.study import PLAN_FILE, Plan

    root = Path(study_dir).resolve()
    if not (root / PLAN_FILE).is_file():
        raise FileNotFoundError(f"{root} holds no study ({PLAN_FILE}); run `epsilon-gym study "
                                "run PLAN.yml --out DIR` first")
    plan = Plan.from_file(root / PLAN_FILE)
    check_seed_specs(plan)
    runs = _finished_runs(root, plan)
    records = _score_all(root, plan, runs, plan.eval_seeds, "eval", progress, workers=workers)
    return root, plan, runs, results(root, plan, runs, records, reps)


def table(study_dirs: Sequence[str | Path], out: str | Path, reps: int = 2000,
          progress: bool = True, workers: int = 1) -> Sequence[Path]:
    """One results table over several studies: ``out`` (a ``.json`` path: ``{"results":
    [...]}``, every study's rows in order, exactly ``RESULT_KEYS`` each) and the markdown
    table beside it (``.md``), with a column naming each row's study."""
    from ..atomic import write_json, write_text
    from ..eval.store import to_json_value

    path = Path(out)
    if path.suffix != ".json":
        raise ValueError(f"--out must be a .json file path, got {str(path)!r}")
    rows, studies, notes = [], [], []
    for d in study_dirs:
        _, plan, _, study_rows = _study_rows(d, reps, progress, workers)
        rows += study_rows
        studies += [plan.name] * len(study_rows)
        notes.append(f"- {plan.name}: eval seeds {plan.eval_seeds}, training seeds "
                     f"{list(plan.seeds)}")
    json_path = write_json(path, to_json_value(
        {"results": [{k: r[k] for k in RESULT_KEYS} for r in rows]}), indent=2)
    md = ["# Training studies", "", TABLE_NOTE, "", *notes, "", *_table_lines(rows, studies)]
    md_path = write_text(path.with_suffix(".md"), "\n".join(md) + "\n")
    return [json_path, md_path]


def report(study_dir: str | Path, out: str | Path, reps: int = 2000,
           progress: bool = True, workers: int = 1) -> Sequence[Path]:
    """Evaluate the study in ``study_dir`` and write ``out/training_results.json`` (exactly
    ``RESULT_KEYS`` per row), ``out/training_results.md`` and the curve PNGs."""
    from ..atomic import writable_dir, write_json, write_text
    from ..eval.store import to_json_value

    out = writable_dir(out)
    root, plan, runs, rows = _study_rows(study_dir, reps, progress, workers)
    refs = _score_all(root, plan, runs, plan.curve_seeds, "curve_refs", progress,
                      learners=False, workers=workers)
    json_path = write_json(out / "training_results.json", to_json_value(
        {"results": [{k: r[k] for k in RESULT_KEYS} for r in rows]}), indent=2)
    md_path = write_text(out / "training_results.md", markdown(plan, rows))
    return [json_path, md_path, *plot_curves(root, plan, runs, refs, out)]
