"""Find and read demonstration datasets (Minari) as flat (observation, action) arrays."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .collect import WORK_DIR, require_minari


@dataclass
class Demonstrations:
    """Flat transitions: ``obs[i]`` was labelled ``acts[i]``; ``episode[i]`` is its episode."""

    obs: np.ndarray
    acts: np.ndarray
    episode: np.ndarray

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def episodes(self) -> int:
        return int(len(np.unique(self.episode)))

    def first_episodes(self, n: int) -> Demonstrations:
        """The transitions of the first ``n`` episodes (in recording order)."""
        ids = list(dict.fromkeys(self.episode.tolist()))[:n]
        keep = np.isin(self.episode, ids)
        return Demonstrations(self.obs[keep], self.acts[keep], self.episode[keep])

    def append(self, obs: np.ndarray, acts: np.ndarray, episode: np.ndarray) -> Demonstrations:
        return Demonstrations(np.concatenate([self.obs, obs]), np.concatenate([self.acts, acts]),
                              np.concatenate([self.episode, episode]))


def find_dataset_dir(path: str | Path, dataset_id: str | None = None) -> Path:
    """The Minari ``data`` folder for ``path``: a dataset folder, its ``data`` folder, or a
    datasets root holding exactly one dataset (or ``dataset_id``)."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"dataset path {str(p)!r} does not exist")
    if dataset_id:
        p = p / dataset_id
        if not (p / "data" / "metadata.json").is_file():
            raise FileNotFoundError(f"no Minari dataset {dataset_id!r} under {path}")
    if (p / "metadata.json").is_file():
        return p
    if (p / "data" / "metadata.json").is_file():
        return p / "data"
    found = sorted(m.parent for m in p.rglob("data/metadata.json") if WORK_DIR not in m.parts)
    if not found:
        raise FileNotFoundError(f"no Minari dataset under {str(p)!r} (expected "
                                ".../data/metadata.json; record one with "
                                "`epsilon-gym collect --out DIR`)")
    if len(found) > 1:
        names = ", ".join(str(f.parent.relative_to(p)) for f in found)
        raise ValueError(f"{p} holds several datasets ({names}); point --dataset at one of them")
    return found[0]


def load_dataset(path: str | Path, dataset_id: str | None = None):
    """``minari.MinariDataset`` for ``path`` (see ``find_dataset_dir``)."""
    require_minari()
    from minari.dataset.minari_dataset import MinariDataset

    return MinariDataset(find_dataset_dir(path, dataset_id))


def recorded_env(dataset) -> tuple[str, dict]:
    """(env id, env config) the dataset was recorded with."""
    spec = dataset.spec.env_spec
    if spec is None:
        raise ValueError("the dataset has no env spec; pass --env explicitly")
    return spec.id, dict(spec.kwargs.get("config") or {})


def to_demonstrations(dataset, max_episodes: int | None = None) -> Demonstrations:
    """All (obs_t, a_t) pairs of the first ``max_episodes`` episodes (the final obs is dropped)."""
    obs, acts, ep = [], [], []
    n = dataset.total_episodes
    if max_episodes is not None:
        n = min(max_episodes, n)
    for episode in dataset.iterate_episodes(range(n)):
        o = np.asarray(episode.observations)
        if isinstance(episode.observations, dict):
            raise ValueError("Dict observations are not supported by the BC trainer")
        t = len(episode.actions)
        obs.append(o[:t])
        acts.append(np.asarray(episode.actions))
        ep.append(np.full(t, episode.id, dtype=np.int64))
    if not obs:
        raise ValueError("the dataset has no episodes")
    return Demonstrations(np.concatenate(obs).astype(np.float32), np.concatenate(acts),
                          np.concatenate(ep))


def dataset_summary(dataset) -> dict:
    """Counts and spaces, for logs and the resolved config."""
    meta = dataset.storage.metadata
    extra = meta.get("epsilon_gym_collect")
    return {"total_episodes": int(dataset.total_episodes), "total_steps": int(dataset.total_steps),
            "dataset_id": meta.get("dataset_id"),
            "observation_space": str(dataset.observation_space),
            "action_space": str(dataset.action_space),
            "collect": json.loads(extra) if isinstance(extra, str) else extra}
