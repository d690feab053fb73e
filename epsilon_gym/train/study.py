"""A training study: learners (bc, dagger, ppo, bc+ppo) against an expert on envs x action
types x seeds. Every run is an ordinary ``epsilon-gym train`` run dir, trained in order in a
child process and skipped once finished; demos are collected once per (env, action type); its
checkpoints are scored on a few seeds by ``epsilon-gym evaluate`` (learning curves). Plan
format and layout: docs/training.md ("Study").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .common import write_json, write_yaml

METHODS = ("bc", "dagger", "ppo", "bc+ppo")  # also the order of a seed's runs
IMITATION = ("bc", "dagger")  # need demos; their curves are against expert labels
ACTION_TYPES = ("semantic", "continuous")
PLAN_FILE = "plan.yml"
DONE_FILE = "study.json"  # written last in a run dir: the run is finished
POINTS_FILE = "points.json"  # in RUN/curve: which model each curve point evaluates
CURVE_DIR = "curve"
PLAN_KEYS = ("name", "envs", "methods", "experts", "seeds", "budgets", "curve_seeds",
             "eval_seeds", "env_config", "demo_noise", "hyperparams", "baseline")
REQUIRED_KEYS = ("envs", "methods", "experts", "seeds", "budgets", "curve_seeds", "eval_seeds")
BUDGET_KEYS = ("demo_episodes", "dagger_rounds", "dagger_episodes_per_round", "ppo_steps",
               "eval_interval")
RESUME_MAY_CHANGE = ("seeds",)  # more seeds may be added to a study on resume
RL_METHODS = ("ppo", "bc+ppo")  # the methods trained for ``budgets.ppo_steps``
# Budgets a resumed study may raise: its ppo / dagger runs train on from where they stopped.
GROWABLE_BUDGETS = ("ppo_steps", "dagger_rounds")
# A callable that runs ``epsilon-gym <args>`` with its output appended to ``log``.
Runner = Callable[[Sequence[str], Path], None]


@dataclass(frozen=True)
class Budgets:
    """Per-run budgets. ``demo_episodes``: expert episodes per (env, action type), shared by
    bc, dagger and bc+ppo; ``dagger_rounds`` x ``dagger_episodes_per_round`` rollout episodes;
    ``ppo_steps`` env steps (ppo, bc+ppo), a checkpoint scored every ``eval_interval``."""

    demo_episodes: int
    dagger_rounds: int
    dagger_episodes_per_round: int
    ppo_steps: int
    eval_interval: int


@dataclass(frozen=True)
class Plan:
    """A study plan (``Plan.from_yaml``). ``envs``: (env id, action types) pairs; ``experts``:
    (action type, agent) pairs; ``curve_seeds`` / ``eval_seeds``: seed specs in the CLI syntax
    (``"1000-1004"``); ``demo_noise``: DART noise std per action type (``collect --noise``);
    ``hyperparams``: per-method flat overrides of ``train/hyperparams/<algo>.yml`` (bc+ppo:
    over ppo's); ``baseline``: the agent drawn as a reference level next to the expert."""

    envs: tuple[tuple[str, tuple[str, ...]], ...]
    methods: tuple[str, ...]
    experts: tuple[tuple[str, str], ...]
    seeds: tuple[int, ...]
    budgets: Budgets
    curve_seeds: str
    eval_seeds: str
    name: str = "study"
    env_config: dict = field(default_factory=dict)
    demo_noise: tuple[tuple[str, float], ...] = ()
    hyperparams: dict = field(default_factory=dict)
    baseline: str = "idm"

    @classmethod
    def from_yaml(cls, text: str, what: str = "plan") -> Plan:
        """Parse and validate a plan; ``ValueError`` naming the key and what is allowed."""
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"{what} is not valid YAML: {exc}") from None
        return cls.from_dict(data, what)

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> Plan:
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"plan file {str(p)!r} does not exist")
        return cls.from_yaml(p.read_text(), f"plan {p}")

    @classmethod
    def from_dict(cls, data: Any, what: str = "plan") -> Plan:
        if not isinstance(data, dict):
            raise ValueError(f"{what} must be a YAML mapping with keys {', '.join(PLAN_KEYS)}")
        unknown = sorted(set(data) - set(PLAN_KEYS))
        if unknown:
            raise ValueError(f"{what}: unknown key(s) {unknown}; allowed: {list(PLAN_KEYS)}")
        missing = [k for k in REQUIRED_KEYS if k not in data]
        if missing:
            raise ValueError(f"{what}: missing key(s) {missing}")
        methods = _methods(data["methods"], what)
        envs = _envs(data["envs"], what)
        experts = _experts(data["experts"], {a for _, types in envs for a in types}, what)
        plan = cls(envs=envs, methods=methods, experts=experts,
                   seeds=_int_list(data["seeds"], "seeds", what),
                   budgets=_budgets(data["budgets"], methods, what),
                   curve_seeds=_seed_spec(data["curve_seeds"], "curve_seeds", what),
                   eval_seeds=_seed_spec(data["eval_seeds"], "eval_seeds", what),
                   name=str(data.get("name") or "study"),
                   env_config=_mapping(data.get("env_config"), "env_config", what),
                   demo_noise=_noise(data.get("demo_noise"), what),
                   hyperparams=_hyperparams(data.get("hyperparams"), what),
                   baseline=str(data.get("baseline") or "idm"))
        if "action" in plan.env_config:
            raise ValueError(f"{what}: env_config may not set 'action'; list the action types "
                             "under envs")
        return plan

    def to_dict(self) -> dict:
        """The plan as ``from_dict`` reads it (what ``DIR/plan.yml`` holds)."""
        return {"name": self.name, "envs": {e: list(a) for e, a in self.envs},
                "methods": list(self.methods), "experts": dict(self.experts),
                "seeds": list(self.seeds), "budgets": vars(self.budgets).copy(),
                "curve_seeds": self.curve_seeds, "eval_seeds": self.eval_seeds,
                "env_config": dict(self.env_config), "demo_noise": dict(self.demo_noise),
                "hyperparams": {k: dict(v) for k, v in self.hyperparams.items()},
                "baseline": self.baseline}

    def expert(self, action_type: str) -> str:
        return dict(self.experts)[action_type]

    def groups(self) -> list[tuple[str, str]]:
        """(env id, action type) pairs, in plan order."""
        return [(env_id, a) for env_id, types in self.envs for a in types]

    def runs(self) -> list[StudyRun]:
        """Every run, in the order they are trained (a seed's bc before its bc+ppo)."""
        order = [m for m in METHODS if m in self.methods]
        return [StudyRun(m, env_id, a, s) for env_id, a in self.groups() for s in self.seeds
                for m in order]


@dataclass(frozen=True)
class StudyRun:
    """One (method, env, action type, seed) training run."""

    method: str
    env_id: str
    action_type: str
    seed: int

    def path(self, root: str | os.PathLike) -> Path:
        """``ROOT/runs/<method>/<Env-vN>/<action type>/seed-<seed>``."""
        return (Path(root) / "runs" / self.method / short_env(self.env_id) / self.action_type
                / f"seed-{self.seed}")


@dataclass(frozen=True)
class CurvePoint:
    """One scored model of a run: its ``agent`` name (``sb3:<zip>``), the env steps and the
    expert labels it was trained on."""

    agent: str
    env_steps: int
    expert_labels: int


# ---- plan validation -----------------------------------------------------------------------
def _methods(value: Any, what: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{what}: methods must be a non-empty list of {list(METHODS)}")
    bad = [m for m in value if m not in METHODS]
    if bad:
        raise ValueError(f"{what}: unknown method(s) {bad} in methods; allowed: {list(METHODS)}")
    if "bc+ppo" in value and "bc" not in value:
        raise ValueError(f"{what}: methods lists bc+ppo, which starts from the bc run of the "
                         "same seed: list bc too")
    return tuple(dict.fromkeys(value))


def _envs(value: Any, what: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    if not isinstance(value, dict) or not value:
        raise ValueError(f"{what}: envs must be a mapping env id -> list of action types "
                         f"({list(ACTION_TYPES)}), e.g. {{epsilon_gym/Exit-v0: [semantic]}}")
    from ..agents.episode import check_env_id

    out = []
    for env_id, types in value.items():
        check_env_id(str(env_id))
        if not isinstance(types, list) or not types:
            raise ValueError(f"{what}: envs.{env_id} must be a non-empty list of action types "
                             f"({list(ACTION_TYPES)})")
        bad = [a for a in types if a not in ACTION_TYPES]
        if bad:
            raise ValueError(f"{what}: envs.{env_id}: unknown action type(s) {bad}; allowed: "
                             f"{list(ACTION_TYPES)}")
        out.append((str(env_id), tuple(dict.fromkeys(types))))
    return tuple(out)


def _experts(value: Any, needed: set[str], what: str) -> tuple[tuple[str, str], ...]:
    if not isinstance(value, dict):
        raise ValueError(f"{what}: experts must be a mapping action type -> agent name, e.g. "
                         "{semantic: eudm, continuous: eudm+ssc}")
    missing = sorted(needed - set(value))
    if missing:
        raise ValueError(f"{what}: experts has no agent for action type(s) {missing}")
    from ..agents import available_agents

    known = set(available_agents())
    for a, name in value.items():
        if name not in known or str(name).startswith("sb3:"):
            raise ValueError(f"{what}: experts.{a}: unknown agent {name!r}; choose from "
                             f"{sorted(k for k in known if not k.startswith('sb3:'))}")
    return tuple((a, str(value[a])) for a in ACTION_TYPES if a in value and a in needed)


def _int_list(value: Any, key: str, what: str) -> tuple[int, ...]:
    if (not isinstance(value, list) or not value
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)):
        raise ValueError(f"{what}: {key} must be a non-empty list of non-negative integers, "
                         f"got {value!r}")
    return tuple(dict.fromkeys(value))


def _seed_spec(value: Any, key: str, what: str) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        value = str(value)
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{what}: {key} must be a seed spec string such as '1000-1004' or "
                         f"'3,7,9', got {value!r}")
    return value.replace(" ", "")


def _budgets(value: Any, methods: tuple[str, ...], what: str) -> Budgets:
    if not isinstance(value, dict):
        raise ValueError(f"{what}: budgets must be a mapping with keys {list(BUDGET_KEYS)}")
    unknown = sorted(set(value) - set(BUDGET_KEYS))
    if unknown:
        raise ValueError(f"{what}: unknown budgets key(s) {unknown}; allowed: "
                         f"{list(BUDGET_KEYS)}")
    needs = {"demo_episodes": IMITATION + ("bc+ppo",), "dagger_rounds": ("dagger",),
             "dagger_episodes_per_round": ("dagger",), "ppo_steps": ("ppo", "bc+ppo"),
             "eval_interval": ("ppo", "bc+ppo")}
    out = {}
    for key in BUDGET_KEYS:
        used = any(m in methods for m in needs[key])
        v = value.get(key, 0 if not used else None)
        if v is None:
            raise ValueError(f"{what}: budgets.{key} is needed by the methods "
                             f"{[m for m in needs[key] if m in methods]}")
        if not isinstance(v, int) or isinstance(v, bool) or v < (1 if used else 0):
            raise ValueError(f"{what}: budgets.{key} must be an integer >= 1, got {v!r}")
        out[key] = v
    if out["eval_interval"] > out["ppo_steps"]:
        raise ValueError(f"{what}: budgets.eval_interval ({out['eval_interval']}) must be at "
                         f"most budgets.ppo_steps ({out['ppo_steps']})")
    return Budgets(**out)


def _mapping(value: Any, key: str, what: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{what}: {key} must be a mapping, got {value!r}")
    return dict(value)


def _noise(value: Any, what: str) -> tuple[tuple[str, float], ...]:
    value = _mapping(value, "demo_noise", what)
    out = []
    for a, std in value.items():
        if a != "continuous":
            raise ValueError(f"{what}: demo_noise.{a}: DART noise applies to continuous "
                             "actions only (demo_noise: {continuous: STD})")
        if not isinstance(std, (int, float)) or isinstance(std, bool) or std < 0:
            raise ValueError(f"{what}: demo_noise.{a} must be a number >= 0, got {std!r}")
        out.append((a, float(std)))
    return tuple(out)


def _hyperparams(value: Any, what: str) -> dict:
    value = _mapping(value, "hyperparams", what)
    from .config import resolve

    bad = sorted(set(value) - set(METHODS))
    if bad:
        raise ValueError(f"{what}: unknown hyperparams method(s) {bad}; allowed: "
                         f"{list(METHODS)}")
    out = {}
    for m, layer in value.items():
        out[m] = _mapping(layer, f"hyperparams.{m}", what)
        try:  # unknown keys: ValueError listing the allowed ones
            resolve(algo_of(m), "epsilon_gym/Highway-v0", out[m])
        except ValueError as exc:
            raise ValueError(f"{what}: hyperparams.{m}: {exc}") from None
    return out


# ---- helpers -------------------------------------------------------------------------------
def short_env(env_id: str) -> str:
    """``epsilon_gym/Exit-v0`` -> ``Exit-v0``."""
    return env_id.split("/")[-1]


def algo_of(method: str) -> str:
    """The ``train`` algorithm of a method (bc+ppo trains ppo from the bc model)."""
    return "ppo" if method == "bc+ppo" else method


def run_env_config(plan: Plan, env_id: str, action_type: str) -> dict:
    """The env config of every run, demo and evaluation of (``env_id``, ``action_type``): the
    expert's own config (e.g. eudm+ssc: 10 Hz) under the plan's, with the action type."""
    from ..agents import make_agent
    from ..agents.base import with_agent_config

    user = {**plan.env_config, "action": {"type": action_type}}
    return with_agent_config(make_agent(plan.expert(action_type)), user)


def demos_root(root: str | os.PathLike, env_id: str, action_type: str) -> Path:
    """The Minari root of the demos of (``env_id``, ``action_type``)."""
    return Path(root) / "demos" / short_env(env_id) / action_type


def is_done(run_dir: Path) -> bool:
    return (run_dir / DONE_FILE).is_file()


def run_finished(plan: Plan, root: Path, run: StudyRun) -> bool:
    """Whether ``run`` is finished at ``plan``'s budgets (a run of a study extended to more
    ``ppo_steps`` or ``dagger_rounds`` is not, though it holds a done file)."""
    out = run.path(root)
    if not is_done(out):
        return False
    if run.method in RL_METHODS:
        return _finished_ppo(out, plan.budgets.ppo_steps)
    if run.method == "dagger":
        return _finished_dagger(out, plan.budgets.dagger_rounds)
    return True


def _plan_diff(old: dict, new: dict) -> dict:
    """The plan keys that may not change on resume and did, as (old, new) pairs; larger
    ``GROWABLE_BUDGETS`` extend their runs and are allowed."""
    diff = {k: (old[k], new[k]) for k in new if k not in RESUME_MAY_CHANGE and old[k] != new[k]}
    if "budgets" in diff:
        a, b = (dict(d) for d in diff["budgets"])
        grown = all(b.pop(k) >= a.pop(k) for k in GROWABLE_BUDGETS)
        if grown and a == b:
            del diff["budgets"]
    return diff


def run_cli(args: Sequence[str], log: Path) -> None:
    """Run ``epsilon-gym <args>`` in a child process, its output appended to ``log``;
    ``RuntimeError`` naming the command and the log if it fails."""
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    with open(log, "a") as f:
        f.write(f"$ epsilon-gym {' '.join(args)}\n")
        f.flush()
        code = subprocess.call([sys.executable, "-m", "epsilon_gym", *args], stdout=f,
                               stderr=subprocess.STDOUT, env=env)
    if code == 130:
        raise KeyboardInterrupt
    if code != 0:
        raise RuntimeError(f"study: `epsilon-gym {' '.join(args)}` failed (exit {code}); "
                           f"its output is in {log}. Fix the cause and rerun with --resume")


# ---- the study -----------------------------------------------------------------------------
def check_study_dir(root: Path, plan: Plan, resume: bool) -> None:
    """Refuse a folder holding another study, or this one without ``resume``; then store the
    plan in ``root/plan.yml``."""
    stored = root / PLAN_FILE
    if stored.is_file():
        if not resume:
            raise ValueError(f"{root} already holds a study; pass --resume to continue it, or "
                             "choose another --out")
        old = Plan.from_file(stored).to_dict()
        new = plan.to_dict()
        diff = _plan_diff(old, new)
        if diff:
            shown = "; ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in diff.items())
            raise ValueError(f"--resume: the study in {root} has another plan ({shown}); only "
                             f"{list(RESUME_MAY_CHANGE)} may change, and "
                             f"{', '.join('budgets.' + k for k in GROWABLE_BUDGETS)} may grow")
    elif root.is_dir() and any(root.iterdir()):
        raise ValueError(f"--out {root} is not empty and holds no study ({PLAN_FILE}); choose "
                         "an empty or new folder")
    root.mkdir(parents=True, exist_ok=True)
    write_yaml(stored, plan.to_dict())


def run_study(plan: Plan, out: str | os.PathLike, resume: bool = False, progress: bool = True,
              runner: Runner = run_cli, workers: int = 1) -> list[Path]:
    """Train every run of ``plan`` under ``out``, skipping finished ones; return the run dirs.
    ``runner`` runs one ``epsilon-gym`` command (a child process by default). ``workers`` runs
    train at once: the demos of every (env, action type) first, then every run but bc+ppo,
    then bc+ppo (it starts from its seed's bc model); each run is seeded on its own, so the
    results do not depend on ``workers``."""
    from tqdm import tqdm

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    root = Path(out).resolve()
    check_study_dir(root, plan, resume)
    runs = plan.runs()
    done = sum(run_finished(plan, root, r) for r in runs)
    with tqdm(total=len(runs), initial=done, unit="run", disable=not progress,
              desc=f"study {plan.name}") as bar:
        def train(run: StudyRun) -> None:
            bar.set_postfix_str(f"{run.method} {short_env(run.env_id)} {run.action_type} "
                                f"seed {run.seed}")
            train_run(plan, root, run, runner)
            bar.update()

        todo = [r for r in runs if not run_finished(plan, root, r)]
        groups = sorted({(r.env_id, r.action_type) for r in todo if r.method != "ppo"},
                        key=plan.groups().index)
        _parallel(lambda g: collect_demos(plan, root, *g, runner), groups, workers)
        _parallel(train, [r for r in todo if r.method != "bc+ppo"], workers)
        _parallel(train, [r for r in todo if r.method == "bc+ppo"], workers)
    return [r.path(root) for r in runs]


def _parallel(fn: Callable[[Any], Any], items: Sequence[Any], workers: int) -> None:
    """``fn`` over ``items`` in ``workers`` threads (each waits on its child processes); the
    first error is raised once the others have finished. One worker: in this thread, in order
    (an in-process runner may need the main thread, e.g. for signal handlers)."""
    from concurrent.futures import ThreadPoolExecutor

    if workers == 1:
        for item in items:
            fn(item)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for future in [pool.submit(fn, item) for item in items]:
            future.result()


def train_run(plan: Plan, root: Path, run: StudyRun, runner: Runner = run_cli) -> Path:
    """Train one run (collecting its demos first if needed), score its curve points and mark
    it finished; each step resumes what an interrupted attempt left."""
    out = run.path(root)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "study.log"
    env_config = run_env_config(plan, run.env_id, run.action_type)
    start = time.perf_counter()
    if run.method in IMITATION or run.method == "bc+ppo":
        dataset = collect_demos(plan, root, run.env_id, run.action_type, runner)
    hyper = out / "study_hyperparams.yml"
    write_yaml(hyper, method_hyperparams(plan, run))
    common = ["--env", run.env_id, "--out", str(out), "--seed", str(run.seed),
              "--env-config", json.dumps(env_config), "--hyperparams", str(hyper),
              "--no-progress"]
    if run.method == "bc":
        if not _metrics(out):
            (out / "model.zip").unlink(missing_ok=True)  # killed before its metrics: redo
            runner(["train", "bc", "--dataset", str(dataset), *common], log)
    elif run.method == "dagger":
        resume = ["--resume"] if (out / "dagger" / "history.json").is_file() else []
        if not _finished_dagger(out, plan.budgets.dagger_rounds):
            runner(["train", "dagger", "--dataset", str(dataset), *common, *resume], log)
    elif not _finished_ppo(out, plan.budgets.ppo_steps):
        resume = ["--resume"] if (out / "config.yml").is_file() else []
        init = []
        if run.method == "bc+ppo":
            init = ["--init-from", str(bc_model(root, run))]
        runner(["train", "ppo", *common, *init, *resume], log)
    points = curve_points(root, run)
    write_json(out / CURVE_DIR / POINTS_FILE, [vars(p) for p in points])
    runner(["evaluate", *[a for p in points for a in ("--agent", p.agent)], "--env", run.env_id,
            "--seeds", plan.curve_seeds, "--env-config", json.dumps(env_config), "--out",
            str(out / CURVE_DIR), "--resume", "--workers", "1", "--no-plots", "--no-progress",
            "--bootstrap-reps", "200"], log)
    metrics = json.loads((out / "metrics.json").read_text())
    final = points[-1]
    write_json(out / DONE_FILE, {**vars(run), "env_steps": final.env_steps,
                                 "expert_labels": final.expert_labels,
                                 "train_wall_time_s": metrics.get("wall_time_s"),
                                 "study_wall_time_s": round(time.perf_counter() - start, 1)})
    return out


def _metrics(out: Path) -> dict:
    """``out/metrics.json`` of a run with a final model, else ``{}``."""
    if not (out / "model.zip").is_file() or not (out / "metrics.json").is_file():
        return {}
    return json.loads((out / "metrics.json").read_text())


def _finished_dagger(out: Path, rounds: int) -> bool:
    return int(_metrics(out).get("rounds", -1)) >= rounds


def _finished_ppo(out: Path, steps: int) -> bool:
    return int(_metrics(out).get("timesteps", -1)) >= steps


def bc_model(root: Path, run: StudyRun) -> Path:
    """The bc model a bc+ppo run starts from (the bc run of its env, action type and seed)."""
    bc = StudyRun("bc", run.env_id, run.action_type, run.seed).path(root)
    if not is_done(bc):
        raise ValueError(f"bc+ppo {run.path(root)} needs the finished bc run {bc}")
    return bc / "model.zip"


def method_hyperparams(plan: Plan, run: StudyRun) -> dict:
    """The flat ``--hyperparams`` of a run: the plan's budgets (dagger starts from all the
    demos), then its overrides."""
    b, method = plan.budgets, run.method
    if method == "bc":
        layer: dict = {}
    elif method == "dagger":
        layer = {"expert": plan.expert(run.action_type), "rounds": b.dagger_rounds,
                 "episodes_per_round": b.dagger_episodes_per_round,
                 "initial_episodes": b.demo_episodes}
    else:
        layer = {"n_timesteps": b.ppo_steps, "checkpoint_freq": b.eval_interval,
                 "keep_checkpoints": 0}
    layer = {**layer, **plan.hyperparams.get(algo_of(method), {})}
    if method == "bc+ppo":
        layer.update(plan.hyperparams.get("bc+ppo", {}))
    return layer


def collect_demos(plan: Plan, root: Path, env_id: str, action_type: str,
                  runner: Runner = run_cli) -> Path:
    """Collect (or find, or finish) the expert demos of (``env_id``, ``action_type``)."""
    from .collect import default_dataset_id

    expert = plan.expert(action_type)
    dest = demos_root(root, env_id, action_type)
    dataset = dest / default_dataset_id(env_id, expert)
    if (dataset / "collect_stats.json").is_file():
        return dataset
    noise = dict(plan.demo_noise).get(action_type, 0.0)
    args = ["collect", "--agent", expert, "--env", env_id,
            "--episodes", str(plan.budgets.demo_episodes), "--out", str(dest), "--env-config",
            json.dumps(run_env_config(plan, env_id, action_type)), "--resume", "--no-progress"]
    if noise:
        args += ["--noise", str(noise)]
    runner(args, dest / "collect.log")
    return dataset


def curve_points(root: Path, run: StudyRun) -> list[CurvePoint]:
    """The models a run's learning curve scores, in training order: bc its model; dagger every
    round's; ppo every checkpoint and the final model (bc+ppo: its bc model first, at 0 steps).
    PPO checkpoints get the final model's sidecar (with their step count)."""
    out = run.path(root)
    metrics = json.loads((out / "metrics.json").read_text())

    def agent(path: Path) -> str:
        return f"sb3:{path.resolve()}"

    if run.method == "bc":
        return [CurvePoint(agent(out / "model.zip"), 0, int(metrics["expert_labels"]))]
    if run.method == "dagger":
        history = json.loads((out / "dagger" / "history.json").read_text())
        points, steps = [], 0
        for row in history:
            steps += int(row["new_labels"]) if row["round"] > 0 else 0
            points.append(CurvePoint(agent(Path(row["model"])), steps,
                                     int(row["expert_labels"])))
        return points
    from .callbacks import checkpoints

    sidecar = json.loads((out / "model.json").read_text())
    labels = 0
    points = []
    if run.method == "bc+ppo":
        bc = bc_model(root, run)
        labels = int(json.loads(bc.with_suffix(".json").read_text()).get("expert_labels", 0))
        points.append(CurvePoint(agent(bc), 0, labels))
    for steps, path in checkpoints(out / "checkpoints"):
        write_json(path.with_suffix(".json"), {**sidecar, "timesteps": steps})
        points.append(CurvePoint(agent(path), steps, labels))
    final = int(metrics["timesteps"])
    if not points or points[-1].env_steps != final:
        points.append(CurvePoint(agent(out / "model.zip"), final, labels))
    return points


def read_points(run_dir: Path) -> list[CurvePoint]:
    """The curve points stored in a finished run dir."""
    rows = json.loads((run_dir / CURVE_DIR / POINTS_FILE).read_text())
    return [CurvePoint(**r) for r in rows]


def read_done(run_dir: Path) -> dict:
    """A finished run's ``study.json`` (env steps, expert labels, wall times)."""
    return json.loads((run_dir / DONE_FILE).read_text())


