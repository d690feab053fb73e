"""Roll an expert out and record a Minari dataset, in parallel chunks that survive interruption.

Episode ``i`` is reset with seed ``seed + i`` and driven by ``agents.episode.run_episode``; chunk
``k`` (episodes ``[k*chunk_size, (k+1)*chunk_size)``) is a Minari dataset in a hidden work dir,
moved into place when complete; ``resume`` keeps the finished chunks that hold exactly the
seeds asked for. Layout, resume rules and loading: docs/design/train.md.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import gymnasium as gym
import numpy as np

from ..agents.episode import run_episode
from ..atomic import move_into_place, writable_dir
from .common import make_env, write_json

WORK_DIR = ".epsilon_gym_collect"
MANIFEST = "manifest.json"
# The flat numeric subset of envs/info_keys.INFO_KEYS recorded per step (``action`` is None at
# reset and ``rewards`` is a dict, so both are left out; the reward terms are flattened).
RECORDED_INFO_KEYS = (
    "time", "speed", "speed_limit", "crashed", "collision", "at_fault", "offroad", "lane",
    "lane_change", "acceleration", "jerk", "max_abs_jerk", "lateral_acceleration", "min_ttc",
    "time_headway", "progress", "step_progress",
)
REF_EPISODES = 10  # episodes (the run's first seeds) behind the dataset's reference scores
NOISE_STREAM = 0xDA27  # second key of the DART noise generator (first: the reset seed)


@dataclass
class CollectSpec:
    """What to collect. ``dataset_id`` defaults to ``epsilon_gym/<scenario>/<agent>-v0``."""

    agent: str
    env_id: str
    episodes: int
    seed: int = 0
    env_config: dict = field(default_factory=dict)
    chunk_size: int = 10
    dataset_id: str = ""
    noise: float = 0.0  # DART: std of the Gaussian noise added to the executed action

    def __post_init__(self) -> None:
        if not self.noise >= 0.0:
            raise ValueError(f"--noise must be >= 0 (a standard deviation), got {self.noise}")
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if self.chunk_size < 1:
            raise ValueError(f"--chunk-size must be >= 1, got {self.chunk_size}")
        if self.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {self.seed}")
        if not self.dataset_id:
            self.dataset_id = default_dataset_id(self.env_id, self.agent)
        require_minari()
        from minari.dataset.minari_dataset import parse_dataset_id

        parse_dataset_id(self.dataset_id)  # ValueError on a malformed id

    def identity(self) -> dict:
        """The fields a resumed run must share with the interrupted one (``episodes`` may
        change: a kept chunk must hold exactly the seeds the new plan gives it)."""
        d = asdict(self)
        d.pop("episodes")
        if not self.noise:
            d.pop("noise")  # noise-free collections keep the identity they always had
        return d

    def chunks(self) -> list[tuple[int, int, int]]:
        """(chunk index, first episode, end episode) covering ``episodes``."""
        n, size = self.episodes, self.chunk_size
        return [(k, s, min(s + size, n)) for k, s in enumerate(range(0, n, size))]

    def seeds(self, start: int, stop: int) -> list[int]:
        """The reset seeds of episodes ``[start, stop)``."""
        return [self.seed + i for i in range(start, stop)]


def default_dataset_id(env_id: str, agent: str) -> str:
    """``epsilon_gym/Highway-v0`` + ``eudm+ssc`` -> ``epsilon_gym/highway/eudm-ssc-v0``."""
    scenario = env_id.split("/")[-1].rsplit("-v", 1)[0].lower()
    name = "".join(c if c.isalnum() or c in "_-" else "-" for c in agent.split(":")[0].lower())
    return f"epsilon_gym/{scenario}/{name.strip('-') or 'agent'}-v0"


@contextlib.contextmanager
def datasets_root(path: str | os.PathLike) -> Iterator[None]:
    """Temporarily point ``MINARI_DATASETS_PATH`` at ``path``."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(path).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _step_callback_class():
    from minari import StepDataCallback

    class InfoSubsetCallback(StepDataCallback):
        """Keeps a fixed, flat info key set (constant between reset and steps, as Minari needs)."""

        def __call__(self, env, **kwargs):
            data = super().__call__(env, **kwargs)
            info = data["info"] or {}
            flat = {k: info[k] for k in RECORDED_INFO_KEYS if k in info}
            for k, v in (info.get("rewards") or {}).items():
                flat[f"reward_{k}"] = float(v)
            data["info"] = flat
            return data

    return InfoSubsetCallback


class ActionNoise(gym.Wrapper):
    """DART noise: steps the env with ``action + N(0, std^2)`` clipped to the (Box) action
    space, while the collector around it records the clean action. Its generator is reseeded
    from each reset seed (``[seed, NOISE_STREAM]``). ``spec`` is the inner env's: the noise
    belongs to the collection, not to the env recorded as the dataset's (eval) env."""

    def __init__(self, env: gym.Env, std: float) -> None:
        super().__init__(env)
        if not isinstance(env.action_space, gym.spaces.Box):
            raise ValueError(f"--noise needs a continuous (Box) action space, got "
                             f"{env.action_space}; set --env-config "
                             "'{\"action\": {\"type\": \"continuous\"}}' or an expert "
                             "that drives continuous actions (eudm+ssc)")
        self.std = float(std)
        self.rng = np.random.default_rng(NOISE_STREAM)
        self.executed: list[np.ndarray] = []  # the actions really applied (tests, debugging)

    @property
    def spec(self):
        return self.env.spec

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.rng = np.random.default_rng([seed, NOISE_STREAM])
        self.executed = []
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        space = self.env.action_space
        noisy = np.asarray(action, dtype=space.dtype) + self.rng.normal(0.0, self.std,
                                                                         space.shape)
        noisy = np.clip(noisy, space.low, space.high).astype(space.dtype)
        self.executed.append(noisy)
        return self.env.step(noisy)


def _metadata(spec: CollectSpec) -> dict:
    noise = (f"; executed actions: expert action + N(0, {spec.noise}^2) noise, clipped "
             "(recorded actions: the clean expert labels)" if spec.noise else "")
    return {
        "algorithm_name": spec.agent,
        "author": {"epsilon-gym"},
        "description": (f"{spec.agent} rolled out on {spec.env_id}; episode i reset with seed "
                        f"{spec.seed} + i; env config {json.dumps(spec.env_config)}{noise}; "
                        f"infos: {', '.join(RECORDED_INFO_KEYS)} and reward_<term>."),
    }


def require_minari() -> None:
    """``ModuleNotFoundError`` saying how to get Minari (Python >= 3.11) if it is missing."""
    import importlib.util
    import sys

    if importlib.util.find_spec("minari") is None:
        raise ModuleNotFoundError(
            "datasets (collect, bc, dagger) need Minari, which needs Python >= 3.11 (this is "
            f"{sys.version_info.major}.{sys.version_info.minor}): pip install "
            "'minari[create,hdf5]>=0.5.4'", name="minari")


def _chunk_dir(work: Path, index: int) -> Path:
    return work / f"chunk-{index:05d}"


def record_chunk(spec: CollectSpec, index: int, start: int, stop: int, work: Path,
                 on_episode: Callable[[int], None] | None = None) -> Path:
    """Record episodes ``[start, stop)`` into ``work/chunk-<index>`` (a Minari dataset)."""
    import minari

    from ..agents import make_agent

    final = _chunk_dir(work, index)
    tmp_root = work / f".tmp-{index:05d}-{os.getpid()}"
    shutil.rmtree(tmp_root, ignore_errors=True)
    tmp_root.mkdir(parents=True)
    try:
        with datasets_root(tmp_root), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            env = make_env(spec.env_id, spec.env_config)
            if spec.noise:
                env = ActionNoise(env, spec.noise)
            collector = minari.DataCollector(env, step_data_callback=_step_callback_class(),
                                             record_infos=True)
            agent = make_agent(spec.agent)
            for seed in spec.seeds(start, stop):
                run_episode(collector, agent, seed)
                if on_episode is not None:
                    on_episode(1)
            collector.create_dataset("chunk-v0", **_metadata(spec))
            collector.close()
        shutil.rmtree(final, ignore_errors=True)  # a corrupt chunk being redone
        move_into_place(tmp_root / "chunk-v0", final)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return final


def chunk_problem(path: Path, seeds: list[int]) -> str | None:
    """Why the finished chunk at ``path`` cannot be kept for ``seeds`` (None: it can): not
    readable as a Minari dataset, other seeds, or unreadable episode data."""
    from minari.dataset.minari_dataset import MinariDataset

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = MinariDataset(path / "data")
            got = [m.get("seed") for m in ds.storage.get_episode_metadata(range(ds.total_episodes))]
            if [int(s) for s in got] != seeds:
                return f"it holds seeds {got}, not {seeds}"
            for _ in ds.iterate_episodes():
                pass
    except Exception as exc:  # h5py/JSON/Minari errors: any of them means "redo the chunk"
        return f"it cannot be read ({type(exc).__name__}: {exc})"
    return None


# ---- worker processes ------------------------------------------------------------------------
_QUEUE = None


def _init_worker(queue) -> None:
    global _QUEUE
    _QUEUE = queue
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _worker_chunk(spec: CollectSpec, index: int, start: int, stop: int, work: str) -> int:
    record_chunk(spec, index, start, stop, Path(work), on_episode=_QUEUE.put)
    return index


def _chunk_result(future) -> int:
    """The worker's result; its error re-raised, a dead worker as a ``RuntimeError``."""
    try:
        return future.result()
    except BrokenProcessPool:
        raise RuntimeError("a collect worker process died (killed: out of memory, or a "
                           "signal); the finished chunks are kept: rerun with --resume") from None


def _run_parallel(spec: CollectSpec, todo, work: Path, workers: int, bar) -> None:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(queue,)) as pool:
        pending = {pool.submit(_worker_chunk, spec, k, s, e, str(work)) for k, s, e in todo}
        try:
            while pending:
                done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                while not queue.empty():
                    bar.update(queue.get())
                for f in done:
                    _chunk_result(f)
        except BaseException:
            for f in pending:
                f.cancel()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    while not queue.empty():
        bar.update(queue.get())


# ---- the whole collection ----------------------------------------------------------------------
def _work_dir(out: Path, spec: CollectSpec) -> Path:
    return out / WORK_DIR / spec.dataset_id.replace("/", "__")


def _finished_chunks(work: Path) -> list[Path]:
    return sorted(p for p in work.glob("chunk-*") if (p / "data").is_dir())


def _check_manifest(work: Path, spec: CollectSpec, resume: bool) -> None:
    """Refuse to mix runs: an interrupted run with finished chunks needs ``resume`` and the
    same ``identity``. A work dir without finished chunks (a failed start) is discarded."""
    manifest = work / MANIFEST
    if manifest.exists() and not _finished_chunks(work):
        shutil.rmtree(work)
    elif manifest.exists():
        if not resume:
            raise ValueError(f"an interrupted collection of {spec.dataset_id!r} is in {work}; "
                             "rerun with --resume to continue it (or delete that folder)")
        try:
            old = json.loads(manifest.read_text())
        except ValueError:
            raise ValueError(f"--resume: {manifest} is not valid JSON; delete {work} to start "
                             "over") from None
        new = spec.identity()
        diff = {k: (old.get(k), v) for k, v in new.items() if old.get(k) != v}
        if diff:
            raise ValueError(f"--resume: these settings differ from the interrupted run in "
                             f"{work} (old, new): {diff}")
    work.mkdir(parents=True, exist_ok=True)
    write_json(manifest, spec.identity())


def _todo_chunks(work: Path, spec: CollectSpec) -> list[tuple[int, int, int]]:
    """The chunks to record: missing ones, and finished ones that cannot be kept (a warning
    names each of those)."""
    for stale in work.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    todo = []
    for k, s, e in spec.chunks():
        path = _chunk_dir(work, k)
        if not (path / "data").is_dir():
            todo.append((k, s, e))
        elif (problem := chunk_problem(path, spec.seeds(s, e))) is not None:
            warnings.warn(f"collect: recording {path} again: {problem}", stacklevel=3)
            todo.append((k, s, e))
    return todo


def _record(spec: CollectSpec, todo: list, work: Path, workers: int, progress: bool) -> None:
    from tqdm import tqdm

    left = sum(e - s for _, s, e in todo)
    with tqdm(total=spec.episodes, initial=spec.episodes - left, unit="ep",
              disable=not progress, desc=f"collect {spec.agent}") as bar:
        if workers == 1 or len(todo) <= 1:
            for k, s, e in todo:
                record_chunk(spec, k, s, e, work, on_episode=bar.update)
        else:
            _run_parallel(spec, todo, work, min(workers, len(todo)), bar)


def _with_agent_config(spec: CollectSpec) -> CollectSpec:
    """``spec`` with the agent's own env config (e.g. eudm+ssc: continuous actions at 10 Hz)
    under the user's, checked by building the env once."""
    from ..agents import make_agent
    from ..agents.base import with_agent_config

    spec = replace(spec, env_config=with_agent_config(make_agent(spec.agent), spec.env_config))
    env = make_env(spec.env_id, spec.env_config)  # fail fast on a bad env id / config
    try:
        if spec.noise:
            ActionNoise(env, spec.noise)  # fail fast on a discrete action space
    finally:
        env.close()
    return spec


def collect(spec: CollectSpec, out: str | os.PathLike, workers: int = 1, resume: bool = False,
            progress: bool = True) -> Path:
    """Collect ``spec`` into the Minari root ``out``; return the dataset's folder.

    ``workers > 1`` records chunks in that many processes. ``resume`` keeps the finished
    chunks of an interrupted run with the same settings and records only the rest."""
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    out = writable_dir(out)
    spec = _with_agent_config(spec)
    final, work = out / spec.dataset_id, _work_dir(out, spec)
    if final.exists():
        if resume and _finished_as(final, spec):
            shutil.rmtree(work, ignore_errors=True)  # interrupted just after combining
            return final
        raise ValueError(f"dataset {spec.dataset_id!r} already exists in {out}; choose another "
                         "--out or --dataset-id (or delete it)")
    _check_manifest(work, spec, resume)
    todo = _todo_chunks(work, spec)
    start = time.perf_counter()
    _record(spec, todo, work, workers, progress)
    path = _combine(spec, out, work, [k for k, _, _ in spec.chunks()])
    stats = {"episodes": spec.episodes, "recorded_now": sum(e - s for _, s, e in todo),
             "wall_time_s": round(time.perf_counter() - start, 2), "workers": workers}
    shutil.rmtree(work)
    with contextlib.suppress(OSError):
        (out / WORK_DIR).rmdir()
    write_json(path / "collect_stats.json", stats)
    return path


def _finished_as(final: Path, spec: CollectSpec) -> bool:
    """Whether the dataset at ``final`` was collected with exactly ``spec``."""
    try:
        meta = json.loads((final / "data" / "metadata.json").read_text())
        want = {**spec.identity(), "episodes": spec.episodes}
        return json.loads(meta["epsilon_gym_collect"]) == want
    except (OSError, KeyError, ValueError):
        return False


def reference_returns(spec: CollectSpec, expert_returns: list[float]) -> tuple[float, float]:
    """(ref_min_score, ref_max_score): the mean return of the ``random`` agent and of the
    expert (``expert_returns``: its recorded episodes, in order) on the first
    ``min(episodes, REF_EPISODES)`` seeds of ``spec``, on the recorded env config."""
    import numpy as np

    from ..agents import make_agent

    n = min(spec.episodes, REF_EPISODES)
    env = make_env(spec.env_id, spec.env_config)
    try:
        random = make_agent("random")
        low = [run_episode(env, random, seed).episode_return for seed in spec.seeds(0, n)]
    finally:
        env.close()
    return float(np.mean(low)), float(np.mean(expert_returns[:n]))


def _combine(spec: CollectSpec, out: Path, work: Path, indices: list[int]) -> Path:
    """Build ``out/<dataset_id>`` from the chunks: a new dataset with the user's metadata
    (reference scores, eval env, requirements) into which the chunks' episodes are copied."""
    import minari
    from minari.dataset.minari_dataset import MinariDataset, parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces

    from .. import __version__

    parts = [MinariDataset(_chunk_dir(work, k) / "data") for k in indices]
    seeds, returns = [], []
    for part in parts:
        seeds += [m.get("seed") for m in part.storage.get_episode_metadata(
            range(part.total_episodes))]
        returns += [float(ep.rewards.sum()) for ep in part.iterate_episodes()]
    ref_min, ref_max = reference_returns(spec, returns)
    env_spec = parts[0].spec.env_spec
    tmp_root = work / f".combine-{os.getpid()}"
    shutil.rmtree(tmp_root, ignore_errors=True)
    (tmp_root / spec.dataset_id).parent.mkdir(parents=True)
    with datasets_root(tmp_root), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        final_ds = minari.create_dataset_from_buffers(
            spec.dataset_id, [], env=env_spec, eval_env=env_spec,
            observation_space=parts[0].observation_space, action_space=parts[0].action_space,
            ref_min_score=ref_min, ref_max_score=ref_max,
            num_episodes_average_score=min(spec.episodes, REF_EPISODES),
            requirements=[f"epsilon-gym=={__version__}"],
            data_format=parts[0].storage.FORMAT, **_metadata(spec))
        for part in parts:
            final_ds.storage.update_from_storage(part.storage)
        final_ds.storage.update_metadata({"epsilon_gym_collect": json.dumps(
            {**spec.identity(), "episodes": spec.episodes})})
        # update_from_storage drops the per-episode reset seeds (minari 0.5.4): copy them back
        final_ds.storage.update_episode_metadata([{"seed": int(s)} for s in seeds],
                                                 range(len(seeds)))
    final = out / spec.dataset_id
    final.parent.mkdir(parents=True, exist_ok=True)
    move_into_place(tmp_root / spec.dataset_id, final)
    shutil.rmtree(tmp_root, ignore_errors=True)
    namespace = parse_dataset_id(spec.dataset_id)[0]
    if namespace is not None:
        with datasets_root(out), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if namespace not in list_local_namespaces():
                create_namespace(namespace)
    return final
