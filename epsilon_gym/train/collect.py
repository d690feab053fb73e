"""Roll an expert out and record a Minari dataset, in parallel chunks that survive interruption.

Layout under the output root ``OUT`` (a ``MINARI_DATASETS_PATH``-style root)::

    OUT/<dataset_id>/data/...                  the finished Minari dataset
    OUT/.epsilon_gym_collect/<name>/           work dir while collecting (hidden from Minari)
        manifest.json                          what is being collected (checked on --resume)
        chunk-00000/data/...                   finished chunks: Minari datasets of
        chunk-00001/data/...                   episodes [k*chunk_size, (k+1)*chunk_size)

Episode ``i`` is reset with seed ``seed + i`` (env, expert and the global RNGs), so a dataset is
reproducible whatever the worker count or interruptions. A chunk is recorded in a private
temporary directory and renamed into place when complete; on ``--resume`` finished chunks are
kept and the missing ones are recorded. Once all chunks exist they are combined into
``OUT/<dataset_id>`` (also via a temporary directory and a rename) and the work dir is removed.

Load the result with ``load_demonstrations(OUT)`` or with Minari itself::

    MINARI_DATASETS_PATH=OUT python -c "import minari; print(minari.load_dataset('<dataset_id>'))"
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import time
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .common import make_env, write_json

WORK_DIR = ".epsilon_gym_collect"
MAX_STEPS = 100_000
# The flat numeric subset of envs/info_keys.INFO_KEYS recorded per step (``action`` is None at
# reset and ``rewards`` is a dict, so both are left out; the reward terms are flattened).
RECORDED_INFO_KEYS = (
    "time", "speed", "speed_limit", "crashed", "collision", "at_fault", "offroad", "lane",
    "lane_change", "acceleration", "jerk", "max_abs_jerk", "lateral_acceleration", "min_ttc",
    "time_headway", "progress", "step_progress",
)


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

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if self.chunk_size < 1:
            raise ValueError(f"--chunk-size must be >= 1, got {self.chunk_size}")
        if self.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {self.seed}")
        if not self.dataset_id:
            self.dataset_id = default_dataset_id(self.env_id, self.agent)
        from minari.dataset.minari_dataset import parse_dataset_id

        parse_dataset_id(self.dataset_id)  # ValueError on a malformed id

    def identity(self) -> dict:
        """The fields a resumed run must share with the interrupted one."""
        d = asdict(self)
        d.pop("episodes")
        return d

    def chunks(self) -> list[tuple[int, int, int]]:
        """(chunk index, first episode, end episode) covering ``episodes``."""
        n = self.episodes
        return [(k, s, min(s + self.chunk_size, n)) for k, s in enumerate(range(0, n, self.chunk_size))]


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


def _metadata(spec: CollectSpec) -> dict:
    return {
        "algorithm_name": spec.agent,
        "author": {"epsilon-gym"},
        "code_permalink": "https://github.com/epsilon-gym/epsilon-gym (epsilon_gym/train/collect.py)",
        "description": (f"{spec.agent} rolled out on {spec.env_id}; episode i reset with seed "
                        f"{spec.seed} + i; env config {json.dumps(spec.env_config)}; infos: "
                        f"{', '.join(RECORDED_INFO_KEYS)} and reward_<term>."),
    }


def _seed_globals(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)


def record_chunk(spec: CollectSpec, index: int, start: int, stop: int, work: Path,
                 on_episode: Callable[[int], None] | None = None) -> Path:
    """Record episodes ``[start, stop)`` into ``work/chunk-<index>`` (a Minari dataset)."""
    import minari

    from ..agents import make_agent

    final = work / f"chunk-{index:05d}"
    tmp_root = work / f".tmp-{index:05d}-{os.getpid()}"
    shutil.rmtree(tmp_root, ignore_errors=True)
    tmp_root.mkdir(parents=True)
    try:
        with datasets_root(tmp_root), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            env = make_env(spec.env_id, spec.env_config)
            collector = minari.DataCollector(env, step_data_callback=_step_callback_class(),
                                             record_infos=True)
            agent = make_agent(spec.agent)
            for i in range(start, stop):
                seed = spec.seed + i
                _seed_globals(seed)
                obs, info = collector.reset(seed=seed)
                collector.action_space.seed(seed)
                agent.reset(collector, seed=seed)
                for _ in range(MAX_STEPS):
                    obs, _, terminated, truncated, info = collector.step(agent.act(obs, info))
                    if terminated or truncated:
                        break
                else:
                    raise RuntimeError(f"episode with seed {seed} exceeded {MAX_STEPS} steps")
                if on_episode is not None:
                    on_episode(1)
            collector.create_dataset("chunk-v0", **_metadata(spec))
            collector.close()
        os.replace(tmp_root / "chunk-v0", final)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return final


# ---- worker processes ------------------------------------------------------------------------
_QUEUE = None


def _init_worker(queue) -> None:
    global _QUEUE
    _QUEUE = queue
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _worker_chunk(spec: CollectSpec, index: int, start: int, stop: int, work: str) -> int:
    record_chunk(spec, index, start, stop, Path(work), on_episode=_QUEUE.put)
    return index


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
                    f.result()  # re-raise worker errors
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


def _check_manifest(work: Path, spec: CollectSpec, resume: bool) -> None:
    manifest = work / "manifest.json"
    if manifest.exists():
        if not resume:
            raise ValueError(f"an interrupted collection of {spec.dataset_id!r} is in {work}; "
                             "rerun with --resume to continue it (or delete that folder)")
        old = json.loads(manifest.read_text())
        if old != spec.identity():
            diff = {k: (old.get(k), v) for k, v in spec.identity().items() if old.get(k) != v}
            raise ValueError(f"--resume: these settings differ from the interrupted run in {work} "
                             f"(old, new): {diff}")
    write_json(manifest, spec.identity())


def collect(spec: CollectSpec, out: str | os.PathLike, workers: int = 1, resume: bool = False,
            progress: bool = True) -> Path:
    """Collect ``spec`` into the Minari root ``out``; return the dataset's folder.

    ``workers > 1`` records chunks in that many processes. ``resume`` keeps the finished
    chunks of an interrupted run with the same settings and records only the rest."""
    from tqdm import tqdm

    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    from ..agents import make_agent
    from ..agents.base import with_agent_config

    out = Path(out)
    final = out / spec.dataset_id
    # the agent's own env config (e.g. eudm+ssc: continuous actions at 10 Hz) under the user's
    spec = replace(spec, env_config=with_agent_config(make_agent(spec.agent), spec.env_config))
    make_env(spec.env_id, spec.env_config).close()  # fail fast on a bad env id / config
    work = _work_dir(out, spec)
    if final.exists():
        if resume and _finished_as(final, spec):
            shutil.rmtree(work, ignore_errors=True)  # interrupted just after combining
            return final
        raise ValueError(f"dataset {spec.dataset_id!r} already exists in {out}; choose another "
                         "--out or --dataset-id (or delete it)")
    work.mkdir(parents=True, exist_ok=True)
    _check_manifest(work, spec, resume)
    for stale in work.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    chunks = spec.chunks()
    todo = [c for c in chunks if not (work / f"chunk-{c[0]:05d}" / "data").is_dir()]
    done_eps = sum(e - s for k, s, e in chunks if (k, s, e) not in todo)
    start = time.perf_counter()
    with tqdm(total=spec.episodes, initial=done_eps, unit="ep", disable=not progress,
              desc=f"collect {spec.agent}") as bar:
        if workers == 1 or len(todo) <= 1:
            for k, s, e in todo:
                record_chunk(spec, k, s, e, work, on_episode=bar.update)
        else:
            _run_parallel(spec, todo, work, min(workers, len(todo)), bar)
    path = _combine(spec, out, work, [k for k, _, _ in chunks])
    stats = {"episodes": spec.episodes, "recorded_now": spec.episodes - done_eps,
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
        return json.loads(meta["epsilon_gym_collect"]) == {**spec.identity(), "episodes": spec.episodes}
    except (OSError, KeyError, ValueError):
        return False


def _combine(spec: CollectSpec, out: Path, work: Path, indices: list[int]) -> Path:
    import minari
    from minari.dataset.minari_dataset import MinariDataset, parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces

    parts = [MinariDataset(work / f"chunk-{k:05d}" / "data") for k in indices]
    tmp_root = work / f".combine-{os.getpid()}"
    shutil.rmtree(tmp_root, ignore_errors=True)
    (tmp_root / spec.dataset_id).parent.mkdir(parents=True)
    with datasets_root(tmp_root), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        combined = minari.combine_datasets(parts, spec.dataset_id)
        meta = _metadata(spec)
        meta["epsilon_gym_collect"] = json.dumps({**spec.identity(), "episodes": spec.episodes})
        combined.storage.update_metadata(meta)
        # combine_datasets drops the per-episode reset seeds (minari 0.5.4): copy them back
        seeds = [m.get("seed") for part in parts
                 for m in part.storage.get_episode_metadata(range(part.total_episodes))]
        combined.storage.update_episode_metadata([{"seed": int(s)} for s in seeds],
                                                 range(len(seeds)))
    final = out / spec.dataset_id
    final.parent.mkdir(parents=True, exist_ok=True)
    os.replace(tmp_root / spec.dataset_id, final)
    shutil.rmtree(tmp_root, ignore_errors=True)
    namespace = parse_dataset_id(spec.dataset_id)[0]
    if namespace is not None:
        with datasets_root(out), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if namespace not in list_local_namespaces():
                create_namespace(namespace)
    return final
