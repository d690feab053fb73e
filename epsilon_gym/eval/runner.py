"""Run agents on env ids for lists of seeds and stream one record per episode to disk.

Each episode is a fresh env and agent driven by ``agents.episode.run_episode``, so it is
deterministic in its seed whatever the worker count or order (only ``sb3:`` agents are cached
per process). Decision latency counts the ``act`` calls that planned. See docs/design/eval.md.
"""

from __future__ import annotations

import importlib
import json
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..agents.base import with_agent_config
from ..agents.episode import Episode, Step, make_env, run_episode
from ..atomic import writable_dir
from .metrics import episode_metrics
from .store import EpisodeStore, Key, canonical_config, config_hash, file_sha1, record_key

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

    def describe(self) -> str:
        """The episode in words, for error messages."""
        return (f"agent={self.agent!r} env={self.env_id!r} seed={self.seed} "
                f"config={self.config_json}")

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


def _get_agent(name: str):
    from ..agents import make_agent

    if not name.startswith("sb3:"):
        return make_agent(name)
    if name not in _AGENT_CACHE:
        _AGENT_CACHE[name] = make_agent(name)
    return _AGENT_CACHE[name]


def _info(info: dict) -> dict:
    return {k: v for k, v in info.items() if k not in _DROP_INFO}


class _Recorder:
    """``run_episode`` hooks keeping the infos the metrics need and, if asked, the frames."""

    def __init__(self, env, agent, video: bool, label: str = ""):
        from .video import EpisodeRecorder

        self.infos: list[dict] = []
        self.video = EpisodeRecorder(env, agent, label) if video else None

    def on_reset(self, obs, info: dict) -> None:
        self.infos.append(_info(info))
        if self.video is not None:
            self.video.on_reset(obs, info)

    def on_step(self, step: Step) -> None:
        self.infos.append(_info(step.info))
        if self.video is not None:
            self.video.on_step(step)


def _play(spec: EpisodeSpec) -> tuple[Episode, _Recorder]:
    """One episode of ``spec`` through the one episode loop; the env is closed after it."""
    recording = spec.video_path is not None
    agent = _get_agent(spec.agent)
    env = make_env(spec.env_id, with_agent_config(agent, spec.config),
                   "rgb_array" if recording else None)
    rec = _Recorder(env, agent, recording, spec.agent)
    try:
        ep = run_episode(env, agent, spec.seed, on_reset=rec.on_reset, on_step=rec.on_step)
        if recording:
            from .video import write_video

            write_video(spec.video_path, rec.video.frames(), fps=_fps(env, rec.infos))
    finally:
        env.close()
    return ep, rec


def _run(spec: EpisodeSpec) -> dict:
    import_plugins(spec.imports)
    import epsilon_gym

    start = time.perf_counter()
    ep, rec = _play(spec)
    record = {
        "agent": spec.agent, "env_id": spec.env_id, "seed": int(spec.seed),
        "config_hash": config_hash(spec.config), "config": spec.config,
        "fingerprint": spec.fingerprint, "package_version": epsilon_gym.__version__,
        "return": ep.episode_return, "wall_time_s": time.perf_counter() - start,
    }
    record.update(episode_metrics(rec.infos, ep.terminated, ep.truncated, ep.latencies))
    if spec.video_path is not None:
        record["video"] = Path(spec.video_path).name
    return record


def _fps(env, infos: list[dict]) -> float:
    times = [float(i.get("time", 0.0)) for i in infos]
    if len(times) > 1 and times[-1] > times[0]:
        return (len(times) - 1) / (times[-1] - times[0])
    return float(env.metadata.get("render_fps") or 4)


def run_spec(spec: EpisodeSpec) -> dict:
    """Run one episode and return its record (key fields, metrics, return, wall time)."""
    try:
        return _run(spec)
    except Exception as exc:  # re-raised with the episode and traceback (worker-safe)
        raise EpisodeError(f"episode failed: {spec.describe()}: {exc!r}\n"
                           f"{traceback.format_exc()}") from None


def prepare_out_dir(out_dir: str | Path, resume: bool) -> EpisodeStore:
    """Create ``out_dir``; refuse a non-empty one unless ``resume``. Returns its store."""
    out = Path(out_dir)
    if out.is_dir() and any(out.iterdir()) and not resume:
        raise ValueError(f"output directory {out} is not empty; pass --resume to continue the "
                         "run stored there, or choose another --out")
    return EpisodeStore(writable_dir(out))


def run_specs(specs: Sequence[EpisodeSpec], store: EpisodeStore, backend=None,
              progress: bool = True) -> int:
    """Run the specs whose key is not in ``store`` yet, appending each record as it finishes.
    Returns the number of episodes run now. ``backend``: see ``backends.make_backend``. A
    worker that dies twice on one episode raises ``EpisodeError`` naming it; SIGTERM stops the
    workers and raises ``KeyboardInterrupt``."""
    from tqdm import tqdm

    from .backends import LocalBackend, WorkerDied, sigterm_as_interrupt

    backend = backend or LocalBackend(1)
    done = {record_key(r) for r in store.load(repair=True)}
    pending = [s for s in specs if s.key not in done]
    bar = tqdm(total=len(specs), initial=len(specs) - len(pending), unit="ep",
               disable=not progress, desc="evaluate", dynamic_ncols=True)
    n = 0
    try:
        with sigterm_as_interrupt():
            for record in backend.imap(run_spec, pending, describe=EpisodeSpec.describe):
                store.append(record)
                n += 1
                bar.update()
                bar.set_postfix_str(f"{record['agent']} {record['env_id']} seed "
                                    f"{record['seed']}", refresh=False)
    except WorkerDied as exc:
        raise EpisodeError(f"episode failed: {exc}") from None
    finally:
        bar.close()
        store.close()
    return n


def evaluate(agents: Sequence[str], scenarios: Sequence[tuple[str, Sequence[int], dict]],
             out_dir: str | Path, workers: int | None = None, backend: str = "local",
             resume: bool = False, video: int = 0, video_format: str = "mp4",
             imports: Sequence[str] = (), progress: bool = True, reps: int | None = None,
             plots: bool = True, paired: str | None = None) -> dict:
    """Evaluate ``agents`` on ``scenarios`` ((env_id, seeds, config) each) into ``out_dir``:
    episodes.jsonl, summary.json, leaderboard.md/.csv, plots, videos. Returns the summary.

    ``workers``: parallel episodes (default: one per core). ``resume``: continue the run stored
    in a non-empty ``out_dir`` (episodes already there are not rerun). ``paired``: an agent
    the reports compare every other one with, episode by episode."""
    from . import stats
    from .backends import make_backend
    from .report import write_reports
    from .validate import check_agents, check_envs, check_score_info

    if not agents:
        raise ValueError("no agent given (--agent NAME)")
    if not scenarios:
        raise ValueError("no scenario given (--env ID --seeds SPEC, or --suite NAME)")
    import_plugins(imports)
    check_envs([env_id for env_id, _, _ in scenarios])
    check_score_info(scenarios)
    check_agents(list(dict.fromkeys(agents)))
    if paired is not None and paired not in agents:
        raise ValueError(f"--paired {paired!r} is not one of the agents evaluated "
                         f"({', '.join(dict.fromkeys(agents))})")
    be = make_backend(backend, workers)
    store = prepare_out_dir(out_dir, resume)
    specs = make_specs(agents, scenarios, imports, video, Path(out_dir) / "videos", video_format)
    run_specs(specs, store, be, progress)
    return write_reports(out_dir, reps or stats.DEFAULT_REPS, plots=plots, paired=paired)
