"""Up-front checks of agent names, env ids and env infos, with errors that list what exists
or what is missing."""

from __future__ import annotations

from collections.abc import Sequence

from .metrics import ROUTE_INFO_KEYS, SCORE_INFO_KEYS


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
    from ..agents.episode import registered_env_ids

    return registered_env_ids()


def check_envs(env_ids: Sequence[str]) -> None:
    """``ValueError`` listing the registered env ids if one of ``env_ids`` is unknown."""
    from ..agents.episode import check_env_id

    for env_id in env_ids:
        check_env_id(env_id)


def missing_score_keys(info: dict, route: bool | None = None) -> list[str]:
    """The ``SCORE_INFO_KEYS`` that ``info`` lacks, then (for an env with a route) the
    ``ROUTE_INFO_KEYS`` it lacks. ``route=None``: the env has a route if ``info`` has any route
    key."""
    if route is None:
        route = any(k in info for k in ROUTE_INFO_KEYS)
    keys = SCORE_INFO_KEYS + (ROUTE_INFO_KEYS if route else ())
    return [k for k in keys if k not in info]


def env_has_route(env) -> bool:
    """Whether ``env`` (after reset) gives its ego a route: its ``perceive()`` scene has one."""
    perceive = getattr(env.unwrapped, "perceive", None)
    return callable(perceive) and getattr(perceive(), "route", None) is not None


def check_score_info(scenarios: Sequence[tuple[str, Sequence[int], dict]]) -> None:
    """Reset one env per env id (its first scenario's config and first seed); ``ValueError``
    naming the missing keys if its info cannot give a driving score (an env with a route, see
    ``env_has_route``, or whose info has a route key, needs all of ``ROUTE_INFO_KEYS``)."""
    from ..agents.episode import make_env

    checked: set[str] = set()
    for env_id, seeds, config in scenarios:
        if env_id in checked:
            continue
        checked.add(env_id)
        env = make_env(env_id, config)
        try:
            _, info = env.reset(seed=int(seeds[0]) if len(seeds) else None)
            route = env_has_route(env) or None
        finally:
            env.close()
        missing = missing_score_keys(info, route)
        if missing:
            raise ValueError(f"env {env_id!r} cannot be scored: its info lacks the key(s) "
                             f"{', '.join(missing)} that the driving score needs (an env to "
                             "evaluate returns envs/info_keys.INFO_KEYS in its info)")
