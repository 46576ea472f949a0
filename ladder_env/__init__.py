"""Gymnasium environments in which an HRP-2 humanoid climbs industrial ladders.

``import ladder_env`` registers the environments (also ``gym.register_envs(ladder_env)``):

| id | task | default ladder | max_episode_steps (5 ms each) |
|---|---|---|---|
| LadderClimb-v0 | climb until both feet stand on rung 4 or higher (or the landing) | iso14122 | 72000 (360 s) |
| LadderDescend-v0 | from a high rung, hands grasping, climb down to the floor | iso14122 | 72000 (360 s) |
| LadderMount-v0 | grasp the ladder with both hands, a foot on the first rung | iso14122 | 8000 (40 s) |
| LadderToScaffold-v0 | climb, step onto the platform and stand on it | scaffold | 180000 (900 s) |
| InclinedLadderClimb-v0 | climb the DRC 2013 60 deg ladder to its landing | drc_2013 | 180000 (900 s) |
"""

import importlib

from gymnasium.envs.registration import register

# Registration needs only the entry point's name: the simulator is imported when an environment
# is made, so the mujoco-free modules (actions, observation_layout) serve the expert too.
_LAZY_EXPORTS = {
    "ActionMapping": "ladder_env.actions",
    "CONTROL_PERIOD_S": "ladder_env.ladder_env",
    "EnvOptions": "ladder_env.options",
    "LadderEnv": "ladder_env.ladder_env",
    "PhysicsParameters": "ladder_env.randomization",
    "Randomization": "ladder_env.randomization",
    "observation_structure": "ladder_env.observation_layout",
}


def __getattr__(name: str):
    if name in _LAZY_EXPORTS:
        return getattr(importlib.import_module(_LAZY_EXPORTS[name]), name)
    raise AttributeError(f"module 'ladder_env' has no attribute {name!r}")


ENTRY_POINT = "ladder_env.ladder_env:LadderEnv"
# The time limits give HRP-2 about 90 s a rung. The expert climbs the default ladder at about
# 64 s a rung once both feet are on rung 1 (37 s after the start), each limb's change taking
# 11-16 s: careful, position-controlled, as the seed paper's robot was. At 60 s for
# LadderClimb-v0's four rungs no controller of this robot could have succeeded. The two
# 9-level climbs (8 rungs and a landing) get 900 s.
ENV_IDS = {
    "LadderClimb-v0": (dict(task="climb"), 72000),  # 4 rungs
    "LadderDescend-v0": (dict(task="descend"), 72000),  # 4 rungs down
    "LadderMount-v0": (dict(task="mount"), 8000),
    "LadderToScaffold-v0": (dict(task="to_scaffold", ladder="scaffold"), 180000),  # 8 + landing
    "InclinedLadderClimb-v0": (dict(task="climb", ladder="drc_2013"), 180000),  # 8 + landing
}

for _env_id, (_kwargs, _steps) in ENV_IDS.items():
    register(id=_env_id, entry_point=ENTRY_POINT, kwargs=_kwargs, max_episode_steps=_steps)

__all__ = [
    "ActionMapping",
    "CONTROL_PERIOD_S",
    "ENV_IDS",
    "EnvOptions",
    "LadderEnv",
    "PhysicsParameters",
    "Randomization",
    "observation_structure",
]
