"""The whole-body QP's contacts of a planned stance.

A planned contact (:class:`expert.plan.PlannedContact`) already holds the QP contact's points,
normals, frame and friction (the planner uses :mod:`expert.contacts`' definitions). What the
QP adds is the contact's free motion: a clamp on a round rung may turn about the rung, as the
paper's cylindrical contact does (the planner lets a held clamp turn by up to
``expert.planner.HELD_TURN_RAD`` between stances, so the controller must let it turn too).
"""

from __future__ import annotations

import numpy as np

from expert.contacts import Contact, turning_about_bar, with_frictionless_walls
from expert.plan import PlannedContact
from expert.stances import rung_index
from models.ladder_spec import LadderSpec


def qp_contact(planned: PlannedContact, ladder: LadderSpec) -> Contact:
    """The QP contact of ``planned`` on ``ladder`` (named after its limb)."""
    contact = Contact(planned.limb, planned.frame, planned.kind, planned.points_in_frame,
                      planned.normals_in_frame, planned.friction)
    if planned.kind != "clamp_on_bar":
        return contact
    contact = with_frictionless_walls(contact)
    rung = rung_index(planned.surface)
    if rung is not None and ladder.rung_profile == "round":
        turning_about_bar(contact, rung_axis_point_in_frame(planned.placement_world, ladder,
                                                             rung))
    return contact


def rung_axis_point_in_frame(placement_world: np.ndarray, ladder: LadderSpec,
                             rung: int) -> np.ndarray:
    """(3,) [m] the point of rung ``rung``'s axis (along world y) nearest the frame's origin,
    in the frame of ``placement_world`` (4x4, frame to world)."""
    rotation, origin = placement_world[:3, :3], placement_world[:3, 3]
    centre = ladder.rung_center(rung)
    on_axis = np.array([centre[0], origin[1], centre[2]])
    return rotation.T @ (on_axis - origin)
