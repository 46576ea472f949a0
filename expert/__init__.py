"""The expert of the seed paper: planner, finite-state machine and whole-body QP controller.

``expert.planner`` plans the stances off-line (its posture generators), ``expert.fsm`` and
``expert.climbing_states`` turn them into tasks, ``expert.controller`` runs the whole-body QP
at 200 Hz, and ``expert.policy.ExpertPolicy`` puts them together for the environments. This
package must never import mujoco: the expert sees what the real robot's controller sees,
observations and the known robot and ladder models.
"""
