"""epsilon-gym: interactive highway traffic, the EPSILON planner as expert, and SB3 agents.

Importing the package registers the env ids (string entry points, nothing heavy imported):
``epsilon_gym/Highway-v0``, ``epsilon_gym/CutIn-v0``, ``epsilon_gym/Merge-v0``,
``epsilon_gym/StopAndGo-v0`` and the route scenarios ``epsilon_gym/Exit-v0``,
``epsilon_gym/LaneDrop-v0``, ``epsilon_gym/RampMerge-v0``.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_IDS = {
    "epsilon_gym/Highway-v0": "epsilon_gym.envs.scenarios:HighwayScenarioEnv",
    "epsilon_gym/CutIn-v0": "epsilon_gym.envs.scenarios:CutInEnv",
    "epsilon_gym/Merge-v0": "epsilon_gym.envs.scenarios:MergeEnv",
    "epsilon_gym/StopAndGo-v0": "epsilon_gym.envs.scenarios:StopAndGoEnv",
    "epsilon_gym/Exit-v0": "epsilon_gym.envs.route_scenarios:ExitEnv",
    "epsilon_gym/LaneDrop-v0": "epsilon_gym.envs.route_scenarios:LaneDropEnv",
    "epsilon_gym/RampMerge-v0": "epsilon_gym.envs.route_scenarios:RampMergeEnv",
}


for _id, _entry in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry,
                 vector_entry_point="epsilon_gym.envs.vector:" + _entry.rsplit(":", 1)[1])
