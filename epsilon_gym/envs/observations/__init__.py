"""Observation types: the project's ``kinematics`` (the default) and highway-env's
``Kinematics``, ``OccupancyGrid``, ``TimeToCollision``, ``LidarObservation`` and
``GrayscaleObservation`` under highway-env's names and options (checked by envs/config.py).
Each computes on the traffic arrays; shapes, spaces and options: docs/envs.md.
"""

from __future__ import annotations

from .grid import OccupancyGrid
from .image import GrayscaleObservation
from .kinematics import Kinematics, KinematicsObservation
from .lidar import LidarObservation
from .ttc import TimeToCollision

OBSERVATION_CLASSES = {
    "kinematics": KinematicsObservation,
    "Kinematics": Kinematics,
    "OccupancyGrid": OccupancyGrid,
    "TimeToCollision": TimeToCollision,
    "LidarObservation": LidarObservation,
    "GrayscaleObservation": GrayscaleObservation,
}


def make_observation_type(env, config: dict):
    """The observation type named by ``config["type"]`` with the config's other keys as options
    (a config already checked by ``envs.config.validate``)."""
    kwargs = {k: v for k, v in config.items() if k != "type"}
    return OBSERVATION_CLASSES[config["type"]](env, **kwargs)


__all__ = ["OBSERVATION_CLASSES", "GrayscaleObservation", "Kinematics", "KinematicsObservation",
           "LidarObservation", "OccupancyGrid", "TimeToCollision", "make_observation_type"]
