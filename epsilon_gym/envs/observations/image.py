"""highway-env's ``GrayscaleObservation``: its own renderer draws the highway-env views of the
traffic (envs/mirrors.py) into a (stack_size, width, height) uint8 stack of grayscale frames,
the oldest first."""

from __future__ import annotations

from highway_env.envs.common.observation import GrayscaleObservation as _HighwayGrayscale


class GrayscaleObservation(_HighwayGrayscale):
    name = "GrayscaleObservation"

    def __init__(self, env, observation_shape, stack_size: int, weights, scaling=None,
                 centering_position=None) -> None:
        from ..base import ensure_xdg_runtime_dir  # base imports this module

        ensure_xdg_runtime_dir()  # before the viewer initialises pygame
        # a shape given as a list (JSON, YAML) is a tuple here
        super().__init__(env, tuple(observation_shape), int(stack_size), list(weights),
                         scaling=scaling, centering_position=centering_position)
