"""Up-front checks of agent names and env ids, with errors that list what exists."""

from __future__ import annotations

from collections.abc import Sequence


def check_agents(names: Sequence[str]) -> None:
    """Build each agent once; ``ValueError`` (listing the available agents) if one cannot be."""
    from ..agents import available_agents, make_agent

    for name in names:
        if name.startswith("sb3:"):
            from ..agents.sb3_agent import resolve_model_path

            path = resolve_model_path(name[len("sb3:"):])
            if not path.exists():
                raise ValueError(f"agent {name!r}: no model file {path}")
        try:
            make_agent(name)
        except ValueError as exc:
            if "available" in str(exc):
                raise
            raise ValueError(f"agent {name!r} could not be built: {exc}") from exc
        except Exception as exc:
            raise ValueError(f"agent {name!r} could not be built ({type(exc).__name__}: {exc}); "
                             f"available: {', '.join(available_agents())}") from exc


def available_envs() -> list[str]:
    """The registered namespaced env ids (``epsilon_gym/*``, plugins), gymnasium's own excluded."""
    import gymnasium as gym

    return sorted(i for i, spec in gym.registry.items()
                  if spec.namespace and not str(spec.entry_point).startswith("gymnasium."))


def check_envs(env_ids: Sequence[str]) -> None:
    """``ValueError`` listing the registered env ids if one of ``env_ids`` is unknown."""
    import gymnasium as gym

    for env_id in env_ids:
        try:
            gym.spec(env_id)
        except gym.error.Error as exc:
            listed = available_envs() or sorted(gym.registry)
            raise ValueError(f"unknown env id {env_id!r} ({exc}); available: "
                             f"{', '.join(listed)}") from None
