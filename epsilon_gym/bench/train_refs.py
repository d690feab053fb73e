"""Reference agents for docs/training.md, loaded with ``epsilon-gym evaluate --import train_refs``
(run with ``PYTHONPATH=benchmarks``): ``keep-accelerate`` always sends semantic action 0
(keep lane, accelerate = the ego controller's IDM car following toward the desired speed);
``zero`` sends the zero action of a ``continuous`` env (hold speed and heading)."""

from __future__ import annotations

from epsilon_gym.agents import register_agent


class KeepAccelerate:
    """The constant policy that BC/DAgger/PPO collapse to on Highway-v0."""

    def reset(self, env, seed=None) -> None:
        if env.unwrapped.config["action"]["type"] != "semantic":
            raise ValueError("keep-accelerate needs the semantic action space")

    def act(self, observation, info) -> int:
        return 0


class Zero:
    """Continuous floor: no acceleration, no steering."""

    def reset(self, env, seed=None) -> None:
        self.space = env.action_space

    def act(self, observation, info):
        import numpy as np

        return np.zeros(self.space.shape, dtype=self.space.dtype)


register_agent("keep-accelerate", KeepAccelerate)
register_agent("zero", Zero)
