"""The starting postures: the committed MJCF is the generator's, and the on-ladder inverse
kinematics puts soles and clamps on their rungs, clear of the ladder, in MuJoCo too."""

import mujoco
import numpy as np
import pytest

from ladder_env.initial_posture import (
    PostureNotFoundError,
    descend_stance_candidates,
    descend_start_qpos,
)
from ladder_env.scene import build_scene
from models.hrp2 import GRIPPER_PRESETS, mjcf_path
from models.hrp2.build_mjcf import generate
from models.ladder import LadderSpec, ladder_preset


def test_committed_mjcf_is_what_the_generator_writes():
    assert mjcf_path().read_text() == generate()


@pytest.mark.parametrize("ladder", ["iso14122", "hrp2_2014", "scaffold"])
def test_descend_start_stands_on_rungs_and_holds_them(ladder):
    spec = ladder_preset(ladder)
    model = build_scene(spec)
    stop = GRIPPER_PRESETS["hrp2_2014"].jaw_stop_rad
    qpos, stance = descend_start_qpos(model, spec, wrist_compliance=True, jaw_stop_rad=stop)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    # Soles flat on their rungs' stepping surfaces, within 1 mm.
    for site, rung in (("r_sole", stance.right_foot), ("l_sole", stance.left_foot)):
        assert data.site(site).xpos[2] == pytest.approx(spec.rung_top_z(rung), abs=1e-3)
        assert data.site(site).xmat.reshape(3, 3)[2, 2] > np.cos(np.radians(1.0))
    # Each clamp around its rung: the rung's axis within the cavity, the bar along the hand y.
    for site, rung in (("r_gripper", stance.right_hand), ("l_gripper", stance.left_hand)):
        centre = spec.rung_center(rung)
        offset = data.site(site).xpos - centre
        assert np.hypot(offset[0], offset[2]) < 0.03
        assert abs(data.site(site).xmat.reshape(3, 3)[1, 1]) > 0.99
    # Nothing of the robot sinks into the ladder by more than 3 mm (contact margins).
    depths = [data.contact[i].dist for i in range(data.ncon)]
    assert min(depths, default=0.0) > -3e-3


def test_candidates_stay_on_the_ladder_and_short_ladders_are_refused():
    spec = ladder_preset("iso14122")
    for stance in descend_stance_candidates(spec):
        for rung in (stance.right_foot, stance.left_foot, stance.right_hand, stance.left_hand):
            assert 1 <= rung <= spec.n_rungs
        assert min(stance.right_hand, stance.left_hand) > max(stance.right_foot, stance.left_foot)
    with pytest.raises(PostureNotFoundError, match="too short"):
        descend_stance_candidates(LadderSpec(n_rungs=3))


def test_unreachable_stance_raises_with_the_residual():
    from ladder_env.initial_posture import LadderStance, on_ladder_qpos

    spec = ladder_preset("iso14122")
    model = build_scene(spec)
    # Hands 2 m above the feet: beyond HRP-2's reach.
    with pytest.raises(PostureNotFoundError, match="residual"):
        on_ladder_qpos(model, spec, LadderStance(1, 2, 9, 9), wrist_compliance=True,
                       jaw_stop_rad=0.3)
