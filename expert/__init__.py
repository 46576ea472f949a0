"""The expert of the seed paper: planner, finite-state machine and whole-body QP controller.

Not built yet (issues 3, 4 and 5). This package must never import mujoco: the expert sees what
the real robot's controller sees, observations and the known robot and ladder models.
"""
