"""SB3 callbacks: a tqdm progress bar, atomic checkpoints with pruning, an episode log, and
freezing the actor for the first steps of a BC -> PPO hand-off."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from ..atomic import append_line, atomic_path, write_text

CHECKPOINT_RE = re.compile(r"^model_(\d+)_steps\.zip$")


class TqdmCallback(BaseCallback):
    """A tqdm bar over environment steps (counts resumed steps as done)."""

    def __init__(self, total: int, disable: bool = False) -> None:
        super().__init__()
        self.total, self.disable, self.bar = total, disable, None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=min(self.model.num_timesteps, self.total),
                        unit="step", disable=self.disable, desc=type(self.model).__name__.lower())

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class AtomicCheckpointCallback(CheckpointCallback):
    """``CheckpointCallback`` whose files appear only complete (``atomic.atomic_path``); keeps
    the newest ``keep`` checkpoints (all if ``keep <= 0``). Off-policy replay buffers are saved
    before the model zip, so a model zip always has its buffer."""

    def __init__(self, save_freq: int, save_path: str, keep: int = 3) -> None:
        super().__init__(save_freq, save_path, name_prefix="model", save_replay_buffer=True)
        self.keep = keep

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            save_checkpoint(self.model, self.save_path)
            prune_checkpoints(self.save_path, self.keep)
        return True


def save_checkpoint(model, folder: str | Path) -> Path:
    """Write ``folder/model_<steps>_steps.zip`` (and the replay buffer first, if any)."""
    folder = Path(folder)
    n = model.num_timesteps
    if getattr(model, "replay_buffer", None) is not None:
        with atomic_path(folder / f"model_replay_buffer_{n}_steps.pkl") as tmp:
            model.save_replay_buffer(tmp)
    final = folder / f"model_{n}_steps.zip"
    with atomic_path(final) as tmp:
        model.save(tmp)
    return final


def checkpoints(folder: str | Path) -> list[tuple[int, Path]]:
    """(steps, path) of the complete model checkpoints in ``folder``, oldest first."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := CHECKPOINT_RE.match(p.name))]
    return sorted(found)


def prune_checkpoints(folder: str | Path, keep: int) -> None:
    """Delete all but the newest ``keep`` model checkpoints and all but the newest buffer."""
    ckpts = checkpoints(folder)
    for _, p in ckpts[:-keep] if keep > 0 else []:
        p.unlink(missing_ok=True)
    bufs = sorted(Path(folder).glob("model_replay_buffer_*_steps.pkl"),
                  key=lambda p: int(p.name.split("_")[3]))
    for p in bufs[:-1]:
        p.unlink(missing_ok=True)


def episode_success(info: dict) -> bool:
    """Whether an episode whose last step gave ``info`` succeeded: it completed its route, or
    it ran into the time limit without a route to fail (a time-out fails a route), and the ego
    did not crash."""
    if info.get("crashed", False) or info.get("route_failed", False):
        return False
    return bool(info.get("route_completed", False) or info.get("TimeLimit.truncated", False))


class EpisodeLogCallback(BaseCallback):
    """Appends one JSON line per finished episode (timesteps, return, length, success) to
    ``path``, flushed and fsynced; ``success`` = the route completed, or (without a route)
    truncated by the time limit, without a crash (the driving score's success)."""

    def __init__(self, path: str | Path) -> None:
        super().__init__()
        self.path = Path(path)
        self.file = None

    def _on_training_start(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = open(self.path, "a")

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done and "episode" in info:
                ep = info["episode"]
                row = {"timesteps": int(self.num_timesteps), "return": float(ep["r"]),
                       "length": int(ep["l"]),
                       "success": episode_success(info)}
                append_line(self.file, json.dumps(row))
        return True

    def _on_training_end(self) -> None:
        if self.file is not None:
            self.file.close()


def _log_steps(line: str) -> int | None:
    """The ``timesteps`` of one log line; None if it is not a complete record."""
    try:
        return int(json.loads(line)["timesteps"])
    except (ValueError, KeyError, TypeError):
        return None


def truncate_episode_log(path: str | Path, max_timesteps: int) -> None:
    """Drop log lines after ``max_timesteps`` (the checkpoint a resumed run restarts from) and
    lines that are not complete records (a kill mid-write), with a warning naming the file."""
    p = Path(path)
    if not p.is_file():
        return
    lines = [ln for ln in p.read_text().splitlines() if ln.strip()]
    steps = [_log_steps(ln) for ln in lines]
    bad = sum(s is None for s in steps)
    if bad:
        warnings.warn(f"{p}: dropped {bad} unreadable line(s) (an interrupted write)",
                      stacklevel=2)
    keep = [ln for ln, s in zip(lines, steps, strict=True) if s is not None and s <= max_timesteps]
    write_text(p, "".join(ln + "\n" for ln in keep))


class FreezePolicyCallback(BaseCallback):
    """Train only the value function (actor weights frozen) until ``steps`` env steps, so a
    BC-initialised PPO does not unlearn its policy against an untrained critic."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps, self.frozen = steps, False

    def _actor_params(self):
        p = self.model.policy
        mods = [p.action_net, p.mlp_extractor.policy_net]
        if not p.share_features_extractor:
            mods.append(p.pi_features_extractor)
        params = [q for m in mods for q in m.parameters()]
        if hasattr(p, "log_std"):
            params.append(p.log_std)
        return params

    def _set(self, frozen: bool) -> None:
        for q in self._actor_params():
            q.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self) -> None:
        if self.model.num_timesteps < self.steps:
            self._set(True)

    def _on_rollout_end(self) -> None:
        if self.frozen and self.model.num_timesteps >= self.steps:
            self._set(False)

    def _on_step(self) -> bool:
        return True
