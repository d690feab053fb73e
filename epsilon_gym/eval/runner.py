"""Run agents on env ids for lists of seeds and stream one record per episode to disk.

Each episode is independent and deterministic in its seed, whatever the worker count or order:
a fresh env (``gym.make``) and agent are built for it, then ``env.reset(seed=seed)``,
``env.action_space.seed(seed)``, ``agent.reset(env, seed=seed)``, and Python's, numpy's (and
torch's, if loaded) global RNGs are seeded with ``seed``. Only ``sb3:`` agents are cached per
process (model loading dominates their cost; SB3 policies are stateless between episodes).
Each ``agent.act`` call that plans is timed (wall clock) for the decision-latency metrics (calls
that only track a stored plan, ``last_info["replanned"] is False``, are left out).
"""

from __future__ import annotations

import importlib
import json
import random
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..agents.base import planned_this_step, with_agent_config
from .metrics import episode_metrics
from .store import EpisodeStore, Key, canonical_config, config_hash, file_sha1, record_key

MAX_STEPS = 100_000  # safety cap on steps per episode
_DROP_INFO = ("action", "rewards")  # info entries the metrics do not need
_AGENT_CACHE: dict[str, object] = {}


class EpisodeError(RuntimeError):
    """An episode raised; the message names it and carries the worker's traceback."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run. ``config_json``: canonical env-config overrides; ``imports``: modules
    imported first in whichever process runs it (plugins registering envs or agents);
    ``video_path``: record the episode there (``.gif`` or ``.mp4``) if set; ``fingerprint``:
    see ``fingerprint``."""

    agent: str
    env_id: str
    seed: int
    config_json: str = "{}"
    imports: tuple[str, ...] = ()
    video_path: str | None = None
    fingerprint: str = ""

    @property
    def config(self) -> dict:
        return json.loads(self.config_json)

    @property
    def key(self) -> Key:
        return (self.agent, self.env_id, int(self.seed), config_hash(self.config), self.fingerprint)


def effective_config(env_id: str, config: dict) -> dict | None:
    """The env's default config updated with ``config`` (None if the env class has no
    ``default_config``), read from the registry without building the env."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    entry = gym.spec(env_id).entry_point
    cls = load_env_creator(entry) if isinstance(entry, str) else entry
    if not hasattr(cls, "default_config"):
        return None
    return {**cls.default_config(), **config}


def fingerprint(agent: str, env_id: str, config: dict) -> str:
    """12 hex digits identifying what the agent name and the overrides leave open: the effective
    env config (so a change of a scenario's defaults is seen) and, for ``sb3:<path>`` agents,
    the model file's SHA-1 (so a retrained model at the same path is seen)."""
    model = ""
    if agent.startswith("sb3:"):
        from ..agents.sb3_agent import resolve_model_path

        path = resolve_model_path(agent[len("sb3:"):])
        model = file_sha1(path) if path.is_file() else "missing"
    return config_hash({"env": effective_config(env_id, config), "model": model})


def make_specs(agents: Sequence[str], scenarios: Iterable[tuple[str, Sequence[int], dict]],
               imports: Sequence[str] = (), video: int = 0, video_dir: str | Path | None = None,
               video_format: str = "mp4") -> list[EpisodeSpec]:
    """Specs for every agent x (env_id, seeds, config) scenario, without duplicate keys. The first
    ``video`` seeds of each agent on each scenario get a ``video_path`` in ``video_dir``."""
    from .video import video_filename

    specs, seen = [], set()
    for env_id, seeds, config in scenarios:
        cfg, chash = canonical_config(config), (config_hash(config) if config else "")
        for agent in agents:
            fp = fingerprint(agent, env_id, config)
            for i, seed in enumerate(seeds):
                path = None
                if i < video and video_dir is not None:
                    path = str(Path(video_dir) / video_filename(agent, env_id, seed, video_format,
                                                                   chash))
                spec = EpisodeSpec(agent, env_id, int(seed), cfg, tuple(imports), path, fp)
                if spec.key not in seen:
                    seen.add(spec.key)
                    specs.append(spec)
    return specs


def import_plugins(modules: Sequence[str]) -> None:
    """Import ``epsilon_gym`` (registers its envs) and each plugin module."""
    importlib.import_module("epsilon_gym")
    for m in modules:
        importlib.import_module(m)


def _seed_globals(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    if "torch" in sys.modules:
        sys.modules["torch"].manual_seed(seed)


def _get_agent(name: str):
    from ..agents import make_agent

    if not name.startswith("sb3:"):
        return make_agent(name)
    if name not in _AGENT_CACHE:
        _AGENT_CACHE[name] = make_agent(name)
    return _AGENT_CACHE[name]


def make_env(env_id: str, config: dict, render_mode: str | None = None):
    """``gym.make(env_id, config=config, render_mode=...)`` (no ``config`` kwarg when empty)."""
    import gymnasium as gym

    kwargs = {"render_mode": render_mode} if render_mode else {}
    if config:
        kwargs["config"] = config
    return gym.make(env_id, **kwargs)


def _info(info: dict) -> dict:
    return {k: v for k, v in info.items() if k not in _DROP_INFO}


def _run(spec: EpisodeSpec) -> dict:
    import_plugins(spec.imports)
    import epsilon_gym

    _seed_globals(spec.seed)
    recording = spec.video_path is not None
    agent = _get_agent(spec.agent)
    env = make_env(spec.env_id, with_agent_config(agent, spec.config), "rgb_array" if recording else None)
    frames: list = []
    start = time.perf_counter()
    try:
        obs, info = env.reset(seed=spec.seed)
        env.action_space.seed(spec.seed)
        agent.reset(env, seed=spec.seed)
        infos, latencies, ret, steps = [_info(info)], [], 0.0, 0
        if recording:
            from .video import capture_frame

            frames.append(capture_frame(env, agent))
        terminated = truncated = False
        while not (terminated or truncated):
            if steps >= MAX_STEPS:
                raise RuntimeError(f"episode exceeded {MAX_STEPS} steps without ending")
            t = time.perf_counter()
            action = agent.act(obs, info)
            steps += 1
            if planned_this_step(agent):
                latencies.append(time.perf_counter() - t)
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            infos.append(_info(info))
            if recording:
                frames.append(capture_frame(env, agent))
        if recording:
            from .video import write_video

            write_video(spec.video_path, frames, fps=_fps(env, infos))
    finally:
        env.close()
    record = {
        "agent": spec.agent, "env_id": spec.env_id, "seed": int(spec.seed),
        "config_hash": config_hash(spec.config), "config": spec.config,
        "fingerprint": spec.fingerprint, "package_version": epsilon_gym.__version__,
        "return": ret, "wall_time_s": time.perf_counter() - start,
    }
    record.update(episode_metrics(infos, terminated, truncated, latencies))
    if recording:
        record["video"] = Path(spec.video_path).name
    return record


def _fps(env, infos: list[dict]) -> float:
    times = [float(i.get("time", 0.0)) for i in infos]
    if len(times) > 1 and times[-1] > times[0]:
        return (len(times) - 1) / (times[-1] - times[0])
    return float(env.metadata.get("render_fps") or 4)


def run_episode(spec: EpisodeSpec) -> dict:
    """Run one episode and return its record (key fields, metrics, return, wall time)."""
    try:
        return _run(spec)
    except Exception as exc:  # re-raised with the episode and traceback (worker-safe)
        raise EpisodeError(f"episode failed: agent={spec.agent!r} env={spec.env_id!r} "
                           f"seed={spec.seed} config={spec.config_json}: {exc!r}\n"
                           f"{traceback.format_exc()}") from None


def prepare_out_dir(out_dir: str | Path, resume: bool) -> EpisodeStore:
    """Create ``out_dir``; refuse a non-empty one unless ``resume``. Returns its store."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not resume:
        raise ValueError(f"output directory {out} is not empty; pass --resume to continue the "
                         "run stored there, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    return EpisodeStore(out)


def run_specs(specs: Sequence[EpisodeSpec], store: EpisodeStore, backend=None,
              progress: bool = True) -> int:
    """Run the specs whose key is not in ``store`` yet, appending each record as it finishes.
    Returns the number of episodes run now. ``backend``: see ``backends.make_backend``."""
    from tqdm import tqdm

    from .backends import LocalBackend

    backend = backend or LocalBackend(1)
    done = {record_key(r) for r in store.load(repair=True)}
    pending = [s for s in specs if s.key not in done]
    bar = tqdm(total=len(specs), initial=len(specs) - len(pending), unit="ep",
               disable=not progress, desc="evaluate", dynamic_ncols=True)
    n = 0
    try:
        for record in backend.imap(run_episode, pending):
            store.append(record)
            n += 1
            bar.update()
            bar.set_postfix_str(f"{record['agent']} {record['env_id']} seed {record['seed']}",
                                refresh=False)
    finally:
        bar.close()
        store.close()
    return n


def evaluate(agents: Sequence[str], scenarios: Sequence[tuple[str, Sequence[int], dict]],
             out_dir: str | Path, workers: int | None = None, backend: str = "local",
             resume: bool = False, video: int = 0, video_format: str = "mp4",
             imports: Sequence[str] = (), progress: bool = True, reps: int | None = None,
             plots: bool = True) -> dict:
    """Evaluate ``agents`` on ``scenarios`` ((env_id, seeds, config) each) into ``out_dir``:
    episodes.jsonl, summary.json, leaderboard.md/.csv, plots, videos. Returns the summary.

    ``workers``: parallel episodes (default: one per core). ``resume``: continue the run stored
    in a non-empty ``out_dir`` (episodes already there are not rerun)."""
    from . import stats
    from .backends import make_backend
    from .report import write_reports
    from .validate import check_agents, check_envs

    if not agents:
        raise ValueError("no agent given (--agent NAME)")
    if not scenarios:
        raise ValueError("no scenario given (--env ID --seeds SPEC, or --suite NAME)")
    import_plugins(imports)
    check_envs([env_id for env_id, _, _ in scenarios])
    check_agents(list(dict.fromkeys(agents)))
    be = make_backend(backend, workers)
    store = prepare_out_dir(out_dir, resume)
    specs = make_specs(agents, scenarios, imports, video, Path(out_dir) / "videos", video_format)
    run_specs(specs, store, be, progress)
    return write_reports(out_dir, reps or stats.DEFAULT_REPS, plots=plots)
