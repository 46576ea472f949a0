"""Tests of the Gymnasium environments (ladder_env): API conformance, determinism, seeding,
rendering, pickling, input validation, info/reward/observation contract, and episode ends."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; osmesa does not work here

import pickle  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import warnings  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium.utils.env_checker import check_env as gym_check_env  # noqa: E402
from gymnasium.utils.passive_env_checker import env_render_passive_checker  # noqa: E402
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402

import ladder_env  # noqa: E402
from ladder_env import ladder_env as env_module  # noqa: E402
from ladder_env.initial_posture import half_sitting_qpos  # noqa: E402
from ladder_env.observation import observation_fields  # noqa: E402
from models.errors import InvalidActionError, InvalidEnvOptionError  # noqa: E402
from models.hrp2 import GRIPPER_JOINTS, SERVO_JOINTS  # noqa: E402
from models.ladder import PRESET_NAMES, ladder_preset  # noqa: E402

ISO_DEFAULT_IDS = [i for i, (kw, _) in ladder_env.ENV_IDS.items() if "ladder" not in kw]
CAMERAS = ("side", "front", "back", "track")
SERVO = {name: i for i, name in enumerate(SERVO_JOINTS)}
EXPECTED_INFO_KEYS = {
    "is_success", "success", "failure", "highest_rung", "contacts", "grasping", "servo_on",
    "servo_off_joints", "reward_progress", "reward_effort", "reward_success", "reward_failure",
    "time", "ladder",
}
REWARD_TERMS = ("reward_progress", "reward_effort", "reward_success", "reward_failure")


def rollout(env, actions):
    """Steps ``actions`` (stops at the episode's end); returns the list of step results."""
    results = []
    for action in actions:
        results.append(env.step(action))
        if results[-1][2] or results[-1][3]:
            break
    return results


def assert_same_rollouts(a, b, assert_same):
    assert len(a) == len(b)
    for t, (ra, rb) in enumerate(zip(a, b)):
        obs_a, rew_a, term_a, trunc_a, info_a = ra
        obs_b, rew_b, term_b, trunc_b, info_b = rb
        assert np.array_equal(obs_a, obs_b), f"step {t}: observations differ"
        assert rew_a == rew_b, f"step {t}: rewards {rew_a} != {rew_b}"
        assert (term_a, trunc_a) == (term_b, trunc_b), f"step {t}"
        assert_same(info_a, info_b, f"step {t} info")


# -- 1. checkers ------------------------------------------------------------------------------

def test_gymnasium_check_env(env_id, make_env):
    # The render part of check_env makes an env per declared mode, "human" included, which needs
    # a display: it runs in full under a virtual X server in
    # test_full_gymnasium_check_env_under_xvfb.
    # Here: everything else, plus the passive render checks of the offscreen modes.
    gym_check_env(make_env(env_id).unwrapped, skip_render_check=True)
    for mode in ("rgb_array", "depth_array"):
        env = make_env(env_id, render_mode=mode, width=96, height=64)
        env.reset(seed=0)
        frame = env_render_passive_checker(env.unwrapped)
        assert frame is not None


def test_sb3_check_env(env_id, make_env):
    sb3_check_env(make_env(env_id))


# -- 2. determinism ---------------------------------------------------------------------------

@pytest.mark.parametrize("randomize", [False, True])
def test_same_seed_same_actions_bit_identical(env_id, randomize, make_env, helpers):
    env_a = make_env(env_id, randomize=randomize)
    env_b = make_env(env_id, randomize=randomize)
    obs_a, info_a = env_a.reset(seed=7)
    obs_b, info_b = env_b.reset(seed=7)
    assert np.array_equal(obs_a, obs_b)
    helpers.assert_same(info_a, info_b)
    actions = helpers.small_actions(env_a, 200, seed=1, scale=0.05)
    assert np.array_equal(actions, helpers.small_actions(env_b, 200, seed=1, scale=0.05))
    results_a = rollout(env_a, actions)
    results_b = rollout(env_b, actions)
    # This jitter may shake the descent's weak clamps off the rung late in the 200 steps: then
    # the episode's end must be identical too.
    assert len(results_a) >= 100, f"ended early with {results_a[-1][4]['failure']}"
    assert_same_rollouts(results_a, results_b, helpers.assert_same)
    # The robot moved (a frozen simulation would pass the comparison trivially).
    assert not np.array_equal(results_a[0][0], results_a[-1][0])


# -- 3. reset seeding -------------------------------------------------------------------------

@pytest.mark.parametrize("randomize", [False, True])
def test_same_seed_same_start(env_id, randomize, make_env, helpers):
    env_a = make_env(env_id, randomize=randomize)
    env_b = make_env(env_id, randomize=randomize)
    obs_a, info_a = env_a.reset(seed=123)
    env_b.reset(seed=5)  # a different episode first: the seed alone fixes the start
    obs_b, info_b = env_b.reset(seed=123)
    assert np.array_equal(obs_a, obs_b)
    assert info_a["ladder"] == info_b["ladder"]
    helpers.assert_same(info_a, info_b)


def test_randomized_seeds_differ(env_id, make_env):
    env = make_env(env_id, randomize=True)
    starts = [env.reset(seed=seed) for seed in (0, 1, 2)]
    for i in range(3):
        for j in range(i + 1, 3):
            assert not np.array_equal(starts[i][0], starts[j][0])
    ladders = [info["ladder"] for _, info in starts]
    if env_id in ISO_DEFAULT_IDS:
        assert len(set(ladders)) == 3, "iso14122 is a distribution: each seed draws a ladder"
        # The observation's ladder field tells the robot which ladder it got.
        s = env.unwrapped.observation_structure["ladder"]
        assert not np.array_equal(starts[0][0][s], starts[1][0][s])
    else:
        assert len(set(ladders)) == 1  # fixed presets ignore the generator


def test_randomize_false_is_nominal(env_id, make_env):
    env = make_env(env_id)
    obs_0, info_0 = env.reset(seed=0)
    obs_1, info_1 = env.reset(seed=1)
    assert np.array_equal(obs_0, obs_1)  # nothing is drawn without randomize
    preset = ladder_env.ENV_IDS[env_id][0].get("ladder", "iso14122")
    assert info_0["ladder"] == info_1["ladder"] == ladder_preset(preset)


def physics_state(env):
    u = env.unwrapped
    d, m = u.data, u.model
    return dict(qpos=d.qpos.copy(), qvel=d.qvel.copy(), act=d.act.copy(), ctrl=d.ctrl.copy(),
                qacc_warmstart=d.qacc_warmstart.copy(), time=d.time,
                gainprm=m.actuator_gainprm.copy(), biasprm=m.actuator_biasprm.copy(),
                body_mass=m.body_mass.copy(), geom_friction=m.geom_friction.copy(),
                jnt_stiffness=m.jnt_stiffness.copy(), jnt_range=m.jnt_range.copy())


@pytest.mark.parametrize("randomize", [False, True])
def test_reset_restores_the_full_state(env_id, randomize, make_env, helpers):
    env = make_env(env_id, randomize=randomize)
    env.reset(seed=11)
    actions = helpers.small_actions(env, 60, seed=3)
    rollout(env, actions)
    obs, info = env.reset(seed=4)
    fresh = make_env(env_id, randomize=randomize)
    fresh_obs, fresh_info = fresh.reset(seed=4)
    assert np.array_equal(obs, fresh_obs)
    helpers.assert_same(info, fresh_info)
    helpers.assert_same(physics_state(env), physics_state(fresh), "state")
    # ... and the episodes that follow are the same.
    more = helpers.small_actions(env, 30, seed=9)
    assert_same_rollouts(rollout(env, more), rollout(fresh, more), helpers.assert_same)


def test_reset_after_servo_trip_restores_gains(make_env, helpers):
    env = make_env("LadderClimb-v0", servo_off_after_s=0.01)
    env.reset(seed=0)
    action = helpers.hold_action(env)
    action[SERVO["RARM_JOINT0"]] = -1.0
    results = rollout(env, [action] * 50)
    assert results[-1][4]["failure"] == "servo_off"
    env.reset(seed=0)
    fresh = make_env("LadderClimb-v0", servo_off_after_s=0.01)
    fresh.reset(seed=0)
    helpers.assert_same(physics_state(env), physics_state(fresh), "state")


# -- 4. rendering -----------------------------------------------------------------------------

@pytest.mark.parametrize("camera", CAMERAS)
def test_rgb_array_every_camera(env_id, camera, make_env):
    env = make_env(env_id, render_mode="rgb_array", camera_name=camera, width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50


def test_cameras_see_different_views(make_env):
    frames = []
    for camera in CAMERAS:
        env = make_env("LadderClimb-v0", render_mode="rgb_array", camera_name=camera,
                       width=96, height=64)
        env.reset(seed=0)
        frames.append(env.render())
    for i in range(len(frames)):
        for j in range(i + 1, len(frames)):
            assert not np.array_equal(frames[i], frames[j]), (CAMERAS[i], CAMERAS[j])


def test_depth_array(env_id, make_env):
    env = make_env(env_id, render_mode="depth_array", width=160, height=120)
    env.reset(seed=0)
    depth = env.render()
    assert isinstance(depth, np.ndarray)
    assert depth.shape == (120, 160) and np.issubdtype(depth.dtype, np.floating)
    assert np.all(np.isfinite(depth))
    assert depth.max() - depth.min() > 1e-3  # a range of depths, not a constant


@pytest.mark.parametrize("mode", ["rgb_array", "depth_array"])
@pytest.mark.parametrize("size", [(64, 48), (200, 75), (1920, 1080)])
def test_custom_image_size(mode, size, make_env):
    width, height = size
    env = make_env("LadderClimb-v0", render_mode=mode, width=width, height=height)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape[:2] == (height, width)
    # The whole image is rendered (beyond the model's default offscreen buffer too): the
    # bottom-right corner shows the floor, not unrendered black / far-plane (1.0) depth.
    corner = frame[-max(1, height // 8):, -max(1, width // 8):]
    if mode == "rgb_array":
        assert np.all(corner.reshape(-1, 3).max(axis=1) > 0), "unrendered (black) pixels"
    else:
        assert np.all((corner > 0) & (corner < 1.0)), "unrendered (far-plane) pixels"


def test_render_follows_the_episode(make_env):
    # A randomized ladder rebuilds the scene at reset: the renderer must show the new one.
    env = make_env("LadderClimb-v0", render_mode="rgb_array", randomize=True, width=96,
                   height=64)
    env.reset(seed=0)
    first = env.render()
    env.reset(seed=1)
    second = env.render()
    assert first.shape == second.shape == (64, 96, 3)
    assert not np.array_equal(first, second)
    # and the image changes as the robot moves
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    rollout(env, [action] * 40)
    assert not np.array_equal(second, env.render())


def test_free_camera_and_render_without_mode(make_env):
    env = make_env("LadderClimb-v0", render_mode="rgb_array", camera_id=-1, width=96, height=64,
                   default_camera_config=dict(distance=4.0, azimuth=90.0, elevation=-20.0,
                                              lookat=np.array([0.3, 0.0, 1.0])))
    env.reset(seed=0)
    assert env.render().shape == (64, 96, 3)
    plain = make_env("LadderClimb-v0")
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.unwrapped.render() is None


CHECK_ENV_SCRIPT = textwrap.dedent("""
    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    import ladder_env
    for env_id in ladder_env.ENV_IDS:
        check_env(gym.make(env_id).unwrapped)  # renders every declared mode, "human" included
    print("CHECK-ENV-OK")
""")


def test_full_gymnasium_check_env_under_xvfb():
    # gymnasium's check_env, render checks included: its "human" check needs a display, given
    # by a virtual X server (tests/test_render_human.py tests the human mode itself).
    xvfb = shutil.which("Xvfb")
    assert xvfb is not None, "the human render mode is tested under Xvfb: install xvfb"
    read_fd, write_fd = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0", "640x480x24",
                               "-nolisten", "tcp"], pass_fds=(write_fd,),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as display_pipe:
            display = display_pipe.readline().strip()  # Xvfb writes it once it is ready
        assert display, "Xvfb did not start"
        done = subprocess.run([sys.executable, "-c", CHECK_ENV_SCRIPT], capture_output=True,
                              text=True, timeout=180, env=dict(os.environ, DISPLAY=f":{display}"))
    finally:
        server.terminate()
        server.wait(timeout=10)
    assert done.returncode == 0 and "CHECK-ENV-OK" in done.stdout, done.stdout + done.stderr


NO_DISPLAY_SCRIPT = textwrap.dedent("""
    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    import ladder_env
    from models.errors import DisplayUnavailableError
    env = gym.make("LadderClimb-v0", render_mode="human")
    try:
        env.reset(seed=0)
    except DisplayUnavailableError as error:
        assert "display" in str(error)
        print("RAISED")
""")


def test_human_render_without_display_raises_not_aborts():
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", NO_DISPLAY_SCRIPT], capture_output=True,
                          text=True, timeout=120, env=environ)
    assert done.returncode == 0 and "RAISED" in done.stdout, done.stdout + done.stderr


# -- 5. pickling ------------------------------------------------------------------------------

@pytest.mark.parametrize("randomize", [False, True])
def test_pickle_fresh_env(env_id, randomize, make_env, helpers):
    env = make_env(env_id, randomize=randomize)
    copy = pickle.loads(pickle.dumps(env))
    try:
        obs, info = env.reset(seed=21)
        obs_c, info_c = copy.reset(seed=21)
        assert np.array_equal(obs, obs_c)
        helpers.assert_same(info, info_c)
        actions = helpers.small_actions(env, 50, seed=2)
        assert_same_rollouts(rollout(env, actions), rollout(copy, actions), helpers.assert_same)
    finally:
        copy.close()


@pytest.mark.parametrize("randomize", [False, True])
def test_pickle_mid_episode(env_id, randomize, make_env, helpers):
    env = make_env(env_id, randomize=randomize)
    env.reset(seed=8)
    actions = helpers.small_actions(env, 100, seed=4)
    assert len(rollout(env, actions[:50])) == 50
    copy = pickle.loads(pickle.dumps(env))
    try:
        assert copy.unwrapped.ladder == env.unwrapped.ladder
        helpers.assert_same(physics_state(copy), physics_state(env), "state")
        assert_same_rollouts(rollout(env, actions[50:]), rollout(copy, actions[50:]),
                             helpers.assert_same)
        # The copy's episode clock carried over too (info time and the TimeLimit's count).
        assert copy.unwrapped._step_count == env.unwrapped._step_count == 100
    finally:
        copy.close()


def test_pickle_rendering_env(make_env, helpers):
    env = make_env("LadderClimb-v0", render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    rollout(env, helpers.small_actions(env, 20))
    env.render()  # the renderer (an OpenGL context) is rebuilt, not pickled
    copy = pickle.loads(pickle.dumps(env))
    try:
        # (Right after unpickling, the copy's kinematics are recomputed from qpos while the
        # original still shows those of its last physics substep's start: compare after a step.)
        action = helpers.hold_action(env)
        env.step(action)
        copy.step(action)
        assert np.array_equal(copy.render(), env.render())
    finally:
        copy.close()


def test_pickle_keeps_time_limit(make_env, helpers):
    env = make_env("LadderClimb-v0", max_episode_steps=20)
    env.reset(seed=0)
    hold = helpers.hold_action(env)
    rollout(env, [hold] * 15)
    copy = pickle.loads(pickle.dumps(env))
    try:
        results = rollout(copy, [hold] * 10)
        assert len(results) == 5 and results[-1][3] and not results[-1][2]
    finally:
        copy.close()


# -- 6. bad input -----------------------------------------------------------------------------

@pytest.mark.parametrize("bad, words", [
    (np.full(30, np.nan), ["finite", "nan"]),
    (np.concatenate([np.zeros(29), [np.inf]]), ["finite", "29", "inf"]),
    (np.zeros(29), ["shape", "(30,)", "(29,)"]),
    (np.zeros((30, 1)), ["shape", "(30, 1)"]),
    (np.zeros((2, 30)), ["shape", "(2, 30)"]),
])
def test_bad_action_raises(env_id, bad, words, make_env):
    env = make_env(env_id)
    env.reset(seed=0)
    state = physics_state(env)
    for target in (env, env.unwrapped):
        with pytest.raises(InvalidActionError) as caught:
            target.step(bad)
        assert isinstance(caught.value, ValueError)
        message = str(caught.value).lower()
        for word in words:
            assert word.lower() in message, (word, message)
    # a rejected action leaves the simulation untouched
    for key, value in physics_state(env).items():
        assert np.array_equal(value, state[key]), key


def test_unknown_option_lists_allowed(env_id):
    with pytest.raises(ValueError) as caught:
        gym.make(env_id, bogus=1)
    assert isinstance(caught.value, InvalidEnvOptionError)
    message = str(caught.value)
    assert "bogus" in message
    for option in ("ladder", "gripper", "randomize", "target_rung", "render_mode",
                   "servo_off_after_s", "privileged_observation"):
        assert option in message


@pytest.mark.parametrize("option, value", [
    ("ladder", "no_such_ladder"),
    ("gripper", "no_such_gripper"),
    ("target_rung", 0),
    ("target_rung", -3),
    ("target_rung", 2.5),
    ("render_mode", "foo"),
    ("servo_off_after_s", 0.0),
    ("servo_off_after_s", float("nan")),
    ("randomize", "yes"),
    ("task", "fly"),
    ("wrist_compliance", "no"),
    ("camera_name", "no_such_camera"),
    ("camera_id", 99),
    ("camera_id", -2),
    ("width", 0),
    ("height", -5),
    ("width", 100.5),
])
def test_bad_option_value_raises(option, value):
    with pytest.raises(ValueError) as caught, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gym.make warns of an undeclared render mode first
        gym.make("LadderClimb-v0", **{option: value})
    assert repr(value) in str(caught.value) or str(value) in str(caught.value), caught.value
    if option == "ladder":
        for name in PRESET_NAMES:
            assert name in str(caught.value)


def test_camera_name_and_id_together_rejected():
    with pytest.raises(ValueError, match="camera_name='front'.*camera_id=1"):
        gym.make("LadderClimb-v0", render_mode="rgb_array", camera_name="front", camera_id=1)


def test_camera_id_selects_that_camera(make_env):
    by_name = make_env("LadderClimb-v0", render_mode="rgb_array", camera_name="back", width=96,
                       height=64)
    camera_id = by_name.unwrapped.model.camera("back").id
    by_id = make_env("LadderClimb-v0", render_mode="rgb_array", camera_id=camera_id, width=96,
                     height=64)
    by_name.reset(seed=0)
    by_id.reset(seed=0)
    assert np.array_equal(by_name.render(), by_id.render())


def test_reset_options_rejected(make_env):
    env = make_env("LadderClimb-v0")
    with pytest.raises(ValueError, match="bogus"):
        env.reset(seed=0, options={"bogus": 1})
    nq = env.unwrapped.model.nq
    with pytest.raises(ValueError, match=f"initial_qpos must be {nq} finite"):
        env.reset(seed=0, options={"initial_qpos": np.zeros(3)})
    with pytest.raises(ValueError, match="NaN"):
        env.reset(seed=0, options={"initial_qpos": np.full(nq, np.nan)})
    with pytest.raises(ValueError, match="'middle'"):
        env.reset(seed=0, options={"initial_qpos": np.zeros(nq), "shut_clamps": ["middle"]})


def test_reset_from_a_given_state(make_env):
    """initial_qpos replaces the task's start (unperturbed, even with randomize=True) and
    shut_clamps presses those clamps: the same state twice gives the same observation."""
    env = make_env("LadderDescend-v0", randomize=True)
    _, info = env.reset(seed=3)
    sim = env.unwrapped
    start = sim.data.qpos.copy()  # the task's own start, settled on the ladder
    obs_a, info_a = env.reset(seed=3, options={"initial_qpos": start,
                                               "shut_clamps": ("right", "left")})
    obs_b, _ = env.reset(seed=3, options={"initial_qpos": start,
                                          "shut_clamps": ("right", "left")})
    assert np.array_equal(obs_a, obs_b)
    assert info_a["grasping"]["right_hand"].startswith("rung_")
    jaws = [sim.model.actuator(name).id for name in ("RARM_JOINT6", "LARM_JOINT6")]
    assert np.array_equal(sim.data.ctrl[jaws], sim.model.actuator_ctrlrange[jaws, 0])
    env.reset(seed=3, options={"initial_qpos": start})  # clamps not shut: commanded where they are
    assert np.all(sim.data.ctrl[jaws] > sim.model.actuator_ctrlrange[jaws, 0])


def test_step_before_reset_raises(env_id, make_env):
    env = make_env(env_id)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(action)
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(action)


# -- 7. info, reward, truncation, observation -----------------------------------------------

def test_info_keys_and_reward_terms(env_id, make_env, helpers):
    env = make_env(env_id)
    obs, info = env.reset(seed=0)
    assert set(info) == EXPECTED_INFO_KEYS
    assert info["ladder"] is env.unwrapped.ladder
    assert all(info[term] == 0.0 for term in REWARD_TERMS) and info["time"] == 0.0
    actions = helpers.small_actions(env, 150, seed=6, scale=0.3)
    results = rollout(env, actions)
    for t, (obs, reward, terminated, truncated, info) in enumerate(results, start=1):
        assert set(info) == EXPECTED_INFO_KEYS, t
        assert info["ladder"] is env.unwrapped.ladder
        assert isinstance(reward, float)
        assert reward == pytest.approx(sum(info[term] for term in REWARD_TERMS), abs=1e-12)
        assert info["time"] == pytest.approx(t * ladder_env.CONTROL_PERIOD_S)
        assert info["failure"] in env_module.FAILURES
        assert info["is_success"] == info["success"]
        assert info["servo_on"].shape == (30,) and info["servo_on"].dtype == bool
        assert info["servo_off_joints"] == tuple(
            SERVO_JOINTS[i] for i in np.flatnonzero(~info["servo_on"]))
        assert set(info["highest_rung"]) == set(info["grasping"]) | {"right_foot", "left_foot"}
        assert set(info["contacts"]) == {"right_foot", "left_foot", "right_hand", "left_hand",
                                         "other"}
        assert info["reward_effort"] <= 0.0
        assert terminated == (info["failure"] != "none" or info["reward_success"] > 0)
        assert not truncated


def test_truncated_only_by_time_limit(env_id, make_env, helpers):
    env = make_env(env_id, max_episode_steps=20)
    env.reset(seed=0)
    hold = helpers.hold_action(env)
    for t in range(1, 21):
        obs, reward, terminated, truncated, info = env.step(hold)
        assert not terminated, (t, info["failure"])
        assert truncated == (t == 20), t
    # the environment itself never truncates
    env.reset(seed=0)
    for _ in range(60):
        assert env.unwrapped.step(hold)[3] is False


def test_registered_time_limits(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == ladder_env.ENV_IDS[env_id][1]
    env.close()


@pytest.mark.parametrize("privileged", [False, True])
def test_observation_space_and_structure(env_id, privileged, make_env, helpers):
    env = make_env(env_id, privileged_observation=privileged)
    u = env.unwrapped
    size = 161 if privileged else 136
    assert env.observation_space.shape == (size,)
    assert env.observation_space.dtype == np.float64
    assert env.action_space.shape == (30,) and env.action_space.dtype == np.float32
    # The slices tile the vector in the documented order, without gaps or overlaps.
    structure = u.observation_structure
    assert list(structure) == [name for name, _ in observation_fields(privileged)]
    start = 0
    for name, n in observation_fields(privileged):
        assert structure[name] == slice(start, start + n), name
        start += n
    assert start == size
    assert ladder_env.observation_structure(privileged) == structure

    obs, info = env.reset(seed=0)
    observations = [obs] + [r[0] for r in rollout(env, helpers.small_actions(env, 30))]
    for obs in observations:
        assert env.observation_space.contains(obs)
        assert obs.dtype == np.float64 and np.all(np.isfinite(obs))
    obs = observations[-1]
    assert np.array_equal(obs[structure["servo_on"]], np.ones(30))
    assert obs[structure["target_rung"]][0] == u.task.target_level(u.ladder)
    assert np.array_equal(obs[structure["ladder"]], u.ladder.task_vector())
    quat = obs[structure["imu_orientation"]]
    assert np.linalg.norm(quat) == pytest.approx(1.0, abs=1e-6)
    if privileged:
        assert np.array_equal(obs[structure["base_position"]], u.data.qpos[:3])
        assert np.array_equal(obs[structure["base_orientation"]], u.data.qpos[3:7])


def test_privileged_observation_appends_fields(env_id, make_env, helpers):
    plain = make_env(env_id)
    privileged = make_env(env_id, privileged_observation=True)
    obs_p, _ = privileged.reset(seed=3)
    obs_n, _ = plain.reset(seed=3)
    assert np.array_equal(obs_p[:136], obs_n)
    assert np.array_equal(obs_p[privileged.unwrapped.observation_structure["base_position"]],
                          privileged.unwrapped.data.qpos[:3])
    actions = helpers.small_actions(plain, 20, seed=5)
    for action in actions:
        obs_p = privileged.step(action)[0]
        obs_n = plain.step(action)[0]
        assert np.array_equal(obs_p[:136], obs_n)
        s = privileged.unwrapped.observation_structure
        assert np.array_equal(obs_p[s["base_position"]], privileged.unwrapped.data.qpos[:3])
        assert np.all(np.isin(obs_p[s["contact_level"]], np.arange(-2, 20)))


def test_sensor_noise_only_with_randomize(make_env):
    # randomize's sensor noise changes the sensed fields, not the task fields
    settings = ladder_env.Randomization(ladder=False, friction_scale=None,
                                        ankle_stiffness_nm_per_rad=None,
                                        grip_strength_scale=None, link_mass_scale=None,
                                        sensor_noise=True, initial_posture_noise_rad=None)
    noisy = make_env("LadderClimb-v0", randomize=settings)
    clean = make_env("LadderClimb-v0")
    obs_noisy, _ = noisy.reset(seed=0)
    obs_clean, _ = clean.reset(seed=0)
    s = clean.unwrapped.observation_structure
    assert not np.array_equal(obs_noisy[s["joint_position"]], obs_clean[s["joint_position"]])
    np.testing.assert_allclose(obs_noisy[s["joint_position"]], obs_clean[s["joint_position"]],
                               atol=1e-3)
    for field in ("servo_on", "target_rung", "ladder"):
        assert np.array_equal(obs_noisy[s[field]], obs_clean[s[field]]), field


# -- 8. simulation instability ----------------------------------------------------------------

@pytest.mark.parametrize("blow_up", ["huge_timestep", "huge_velocity"])
def test_unstable_simulation_ends_the_episode(env_id, blow_up, make_env, helpers):
    env = make_env(env_id)
    obs0, _ = env.reset(seed=0)
    hold = helpers.hold_action(env)
    env.step(hold)
    u = env.unwrapped
    if blow_up == "huge_timestep":
        u.model.opt.timestep = 0.5
    else:
        u.data.qvel[:] = 1e4
    obs, reward, terminated, truncated, info = env.step(hold)
    assert terminated and not truncated
    assert info["failure"] == "simulation_unstable"
    assert reward == -env_module.FAILURE_PENALTY
    assert reward == sum(info[term] for term in REWARD_TERMS)
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert set(info) == EXPECTED_INFO_KEYS
    # The next episode is a normal one.
    u.model.opt.timestep = env_module.PHYSICS_TIMESTEP_S
    obs_next, info_next = env.reset(seed=0)
    assert np.array_equal(obs_next, obs0) and info_next["failure"] == "none"
    result = env.step(hold)
    assert not result[2] and result[4]["failure"] == "none"


# -- 9. action mapping -------------------------------------------------------------------------

def test_action_mapping_round_trip(env_id, make_env):
    u = make_env(env_id).unwrapped
    mapping = u.action_mapping
    rng = np.random.default_rng(0)
    for _ in range(50):
        action = rng.uniform(-1.0, 1.0, 30).astype(np.float32)
        targets = mapping.to_joint_targets(action)
        assert targets.shape == (30,)
        low, high = u.model.actuator_ctrlrange.T
        assert np.all(targets >= low - 1e-12) and np.all(targets <= high + 1e-12)
        back = mapping.to_action(targets)
        assert back.dtype == np.float32
        np.testing.assert_allclose(back, action, atol=1e-6)
    # The ends of the range are the command range's ends.
    np.testing.assert_allclose(mapping.to_joint_targets(-np.ones(30)),
                               u.model.actuator_ctrlrange[:, 0])
    np.testing.assert_allclose(mapping.to_joint_targets(np.ones(30)),
                               u.model.actuator_ctrlrange[:, 1])


def test_start_posture_maps_inside_the_action_range(env_id, make_env):
    env = make_env(env_id)
    env.reset(seed=0)
    u = env.unwrapped
    mapping = u.action_mapping
    # unclipped normalized values of the start targets
    raw = (u.data.ctrl - mapping.center) / mapping.half_range
    assert np.all(np.abs(raw) <= 1.0 + 1e-9), raw
    half_sitting = half_sitting_qpos(u.model)[u._servo_qpos]
    raw_hs = (half_sitting - mapping.center) / mapping.half_range
    assert np.all(np.abs(raw_hs) <= 1.0), raw_hs
    np.testing.assert_allclose(mapping.to_joint_targets(mapping.to_action(half_sitting)),
                               half_sitting, atol=1e-6 * mapping.half_range.max())


def test_action_clipping(make_env, helpers):
    env_a = make_env("LadderClimb-v0")
    u = env_a.unwrapped
    mapping = u.action_mapping
    rng = np.random.default_rng(1)
    wild = rng.uniform(-5.0, 5.0, 30)
    np.testing.assert_array_equal(mapping.to_joint_targets(wild),
                                  mapping.to_joint_targets(np.clip(wild, -1, 1)))
    beyond = u.model.actuator_ctrlrange[:, 1] + 1.0
    assert np.array_equal(mapping.to_action(beyond), np.ones(30, dtype=np.float32))
    # stepping an out-of-range action is stepping its clipped version
    env_b = make_env("LadderClimb-v0")
    env_a.reset(seed=0)
    env_b.reset(seed=0)
    big = helpers.hold_action(env_a).astype(np.float64) * 3.0
    for _ in range(10):
        ra = env_a.step(big.astype(np.float32))
        rb = env_b.step(np.clip(big, -1, 1).astype(np.float32))
        assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1]


# -- 10. falls --------------------------------------------------------------------------------

def test_folding_legs_is_a_fall(make_env, helpers):
    env = make_env("LadderClimb-v0")
    env.reset(seed=0)
    action = helpers.hold_action(env)
    for leg in ("RLEG", "LLEG"):
        action[SERVO[f"{leg}_JOINT3"]] = 1.0  # knee fully bent
        action[SERVO[f"{leg}_JOINT2"]] = -1.0  # hip pitch at its minimum
    results = rollout(env, [action] * int(3.0 / ladder_env.CONTROL_PERIOD_S))
    obs, reward, terminated, truncated, info = results[-1]
    assert terminated and not truncated, "folding both legs should end in a fall within 3 s"
    assert info["failure"] == "fall"
    assert info["reward_failure"] == -env_module.FAILURE_PENALTY
    assert not info["is_success"]
    assert all(not r[2] for r in results[:-1])
    assert all(r[4]["failure"] == "none" for r in results[:-1])
    assert np.all(np.isfinite(obs))


def test_limp_robot_falls(make_env):
    env = make_env("LadderClimb-v0")
    env.reset(seed=0)
    u = env.unwrapped
    u.model.actuator_gainprm[:, 0] = 0.0  # every servo limp
    u.model.actuator_biasprm[:, :3] = 0.0
    action = np.zeros(30, dtype=np.float32)
    results = rollout(env, [action] * int(3.0 / ladder_env.CONTROL_PERIOD_S))
    assert results[-1][2] and results[-1][4]["failure"] == "fall"


def test_holding_still_does_not_fall(env_id, make_env, helpers):
    env = make_env(env_id)
    env.reset(seed=0)
    hold = helpers.hold_action(env)
    results = rollout(env, [hold] * 200)  # 1 s
    assert len(results) == 200, results[-1][4]["failure"]


# -- 11. servo protection ---------------------------------------------------------------------

def test_servo_off_is_reported(env_id, make_env, helpers):
    env = make_env(env_id, servo_off_after_s=0.01)
    env.reset(seed=0)
    action = helpers.hold_action(env)
    action[SERVO["RARM_JOINT0"]] = -1.0  # a far target: the shoulder saturates while it swings
    results = rollout(env, [action] * 100)
    obs, reward, terminated, truncated, info = results[-1]
    assert terminated and not truncated
    assert info["failure"] == "servo_off"
    assert "RARM_JOINT0" in info["servo_off_joints"]
    assert reward == pytest.approx(sum(info[t] for t in REWARD_TERMS))
    assert info["reward_failure"] == -env_module.FAILURE_PENALTY
    servo_on = obs[env.unwrapped.observation_structure["servo_on"]]
    assert servo_on[SERVO["RARM_JOINT0"]] == 0.0
    assert np.array_equal(servo_on, info["servo_on"].astype(np.float64))
    off = [SERVO[name] for name in info["servo_off_joints"]]
    assert np.all(servo_on[off] == 0.0) and np.sum(servo_on == 0.0) == len(off)
    assert env.unwrapped.model.actuator_gainprm[SERVO["RARM_JOINT0"], 0] == 0.0  # limp


def block_joint(env, name: str) -> None:
    """Holds a joint in place with a dry friction far above its servo's torque limit."""
    u = env.unwrapped
    dof = u.model.jnt_dofadr[u.model.joint(name).id]
    u.model.dof_frictionloss[dof] = 1e5


def test_blocked_joint_trips_after_the_trip_time(make_env, helpers):
    trip_s = 0.1
    env = make_env("LadderClimb-v0", servo_off_after_s=trip_s)
    env.reset(seed=0)
    block_joint(env, "RARM_JOINT0")
    action = helpers.hold_action(env)
    action[SERVO["RARM_JOINT0"]] = -1.0  # an impossible target for the blocked shoulder
    results = rollout(env, [action] * 100)
    steps = len(results)
    expected = trip_s / ladder_env.CONTROL_PERIOD_S
    assert expected <= steps <= expected + 2, steps  # trips once saturated for > trip_s
    for _, _, terminated, _, info in results[:-1]:
        assert not terminated and info["failure"] == "none" and info["servo_on"].all()
    info = results[-1][4]
    assert info["failure"] == "servo_off" and info["servo_off_joints"] == ("RARM_JOINT0",)


def test_gripper_jaws_are_exempt(make_env, helpers):
    env = make_env("LadderClimb-v0", servo_off_after_s=0.01)
    env.reset(seed=0)
    action = helpers.hold_action(env)
    for jaw in GRIPPER_JOINTS:
        block_joint(env, jaw)
        action[SERVO[jaw]] = -1.0  # presses shut against the (blocked) jaw
    results = rollout(env, [action] * 100)
    assert len(results) == 100
    assert results[-1][4]["servo_on"].all()
    u = env.unwrapped
    jaws = [u.model.actuator(j).id for j in GRIPPER_JOINTS]
    limit = u.model.actuator_forcerange[jaws, 1]
    assert np.all(np.abs(u.data.actuator_force[jaws]) >= 0.99 * limit)  # saturated all along


# -- success ----------------------------------------------------------------------------------

def copy_physics(source, target) -> None:
    """Puts ``target`` (same scene) in ``source``'s simulation state and servo targets."""
    s, t = source.unwrapped, target.unwrapped
    assert s.model.nq == t.model.nq and s.ladder == t.ladder
    for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart"):
        getattr(t.data, name)[:] = getattr(s.data, name)
    mujoco.mj_forward(t.model, t.data)


def test_climb_succeeds_with_both_feet_on_the_target_rung(make_env, helpers):
    # The descent's start stance has the feet on rungs 4 and 5: a climb to rung 4 is done.
    descend = make_env("LadderDescend-v0")
    descend.reset(seed=0)
    climb = make_env("LadderClimb-v0")
    climb.reset(seed=0)
    copy_physics(descend, climb)
    obs, reward, terminated, truncated, info = climb.step(helpers.hold_action(climb))
    assert min(info["highest_rung"]["right_foot"], info["highest_rung"]["left_foot"]) >= 4
    assert terminated and not truncated
    assert info["is_success"] and info["success"] and info["failure"] == "none"
    assert info["reward_success"] == env_module.SUCCESS_BONUS
    assert info["reward_progress"] > 0  # the soles rose by about a metre
    assert reward == pytest.approx(sum(info[t] for t in REWARD_TERMS))


def test_climb_to_a_higher_rung_is_not_yet_done(make_env, helpers):
    descend = make_env("LadderDescend-v0")
    descend.reset(seed=0)
    climb = make_env("LadderClimb-v0", target_rung=6)
    obs, _ = climb.reset(seed=0)
    assert obs[climb.unwrapped.observation_structure["target_rung"]][0] == 6
    copy_physics(descend, climb)
    obs, reward, terminated, truncated, info = climb.step(helpers.hold_action(climb))
    assert not terminated and not info["is_success"] and info["reward_success"] == 0.0


def test_descend_succeeds_with_both_feet_on_the_floor(make_env, helpers):
    standing = make_env("LadderClimb-v0")
    standing.reset(seed=0)
    rollout(standing, [helpers.hold_action(standing)] * 100)  # settle on the floor
    descend = make_env("LadderDescend-v0")
    _, info = descend.reset(seed=0)
    assert not info["is_success"]
    copy_physics(standing, descend)
    obs, reward, terminated, truncated, info = descend.step(helpers.hold_action(standing))
    assert info["contacts"]["right_foot"] == ("floor",) == info["contacts"]["left_foot"]
    assert terminated and info["is_success"] and info["failure"] == "none"
    assert info["reward_success"] == env_module.SUCCESS_BONUS


# -- what the observation senses ------------------------------------------------------------

def test_standing_sensors(make_env, helpers):
    env = make_env("LadderClimb-v0", privileged_observation=True)
    env.reset(seed=0)
    obs = rollout(env, [helpers.hold_action(env)] * 200)[-1][0]
    u = env.unwrapped
    s = u.observation_structure
    np.testing.assert_allclose(obs[s["joint_position"]], u.data.qpos[u._servo_qpos], atol=1e-4)
    assert np.abs(obs[s["joint_velocity"]]).max() < 0.1  # standing still
    np.testing.assert_allclose(obs[s["imu_accelerometer"]], [0, 0, 9.81], atol=0.1)
    assert np.abs(obs[s["imu_gyro"]]).max() < 0.05
    weight = u.model.body_subtreemass[u.model.body("waist").id] * 9.81
    right_z = obs[s["wrench_right_ankle"]][2]
    left_z = obs[s["wrench_left_ankle"]][2]
    assert right_z > 0.3 * weight and left_z > 0.3 * weight  # both legs carry the robot
    assert 0.95 * weight < right_z + left_z <= weight  # all but the feet below the sensors
    assert np.array_equal(obs[s["contact_level"]], [0, 0, -2, -2])  # feet on the floor


def test_descend_start_grasps(make_env):
    env = make_env("LadderDescend-v0", privileged_observation=True)
    obs, info = env.reset(seed=0)
    s = env.unwrapped.observation_structure
    assert obs[s["target_rung"]][0] == 0  # the floor
    assert all(info["grasping"][hand].startswith("rung_") for hand in ("right_hand",
                                                                        "left_hand"))
    levels = obs[s["contact_level"]]
    assert np.all(levels[:2] >= 1) and np.all(levels[2:] > levels[:2].max())
    assert list(info["highest_rung"].values()) == levels.tolist()


@pytest.mark.parametrize("ladder", ["iso14122", "hrp2_2014"])
def test_to_scaffold_needs_a_landing(ladder):
    # Without a platform the task could never succeed: rejected when made.
    with pytest.raises(ValueError, match=f"{ladder}.*to_scaffold"):
        gym.make("LadderToScaffold-v0", ladder=ladder)


def test_registration_through_register_envs():
    import importlib

    module = importlib.import_module("ladder_env")
    gym.register_envs(module)
    for env_id, (kwargs, steps) in ladder_env.ENV_IDS.items():
        spec = gym.spec(env_id)
        assert spec.entry_point == ladder_env.ENTRY_POINT
        assert spec.max_episode_steps == steps
        assert spec.kwargs == kwargs


def test_model_data_and_ladder_are_exposed_like_gymnasium_mujoco_envs():
    env = gym.make("InclinedLadderClimb-v0")
    obs, info = env.reset(seed=3)
    unwrapped = env.unwrapped
    assert isinstance(unwrapped.model, mujoco.MjModel)
    assert isinstance(unwrapped.data, mujoco.MjData)
    assert unwrapped.ladder is info["ladder"]
    assert unwrapped.ladder.name == "drc_2013" and unwrapped.ladder.angle_deg == 60.0
    # The compiled scene's rungs are where the spec says.
    mujoco.mj_forward(unwrapped.model, unwrapped.data)
    for i in range(1, unwrapped.ladder.n_rungs + 1):
        np.testing.assert_allclose(unwrapped.data.geom(f"rung_{i}").xpos,
                                   unwrapped.ladder.rung_center(i), atol=1e-3)
    env.close()


def test_grasp_needs_a_shut_jaw_and_the_bar_in_the_cavity():
    env = gym.make("LadderDescend-v0")
    env.reset(seed=0)
    u = env.unwrapped
    classifier = u._contacts
    for hand, jaw in (("right_hand", "RARM_JOINT6"), ("left_hand", "LARM_JOINT6")):
        # The bar's axis runs through the shut cavity, touching or not.
        assert classifier.bar_in_cavity(u.data, hand).startswith("rung_")
        report = classifier.report(u.data)
        assert report.grasped[hand].startswith("rung_")
        # An open jaw grasps nothing, even around the bar.
        qpos = u.data.qpos.copy()
        u.data.qpos[u.model.jnt_qposadr[u.model.joint(jaw).id]] = 1.2
        mujoco.mj_forward(u.model, u.data)
        assert classifier.report(u.data).grasped[hand] == ""
        u.data.qpos[:] = qpos
        mujoco.mj_forward(u.model, u.data)
    # A hand moved 10 cm away from its rung holds nothing.
    u.data.qpos[0] -= 0.10
    mujoco.mj_forward(u.model, u.data)
    assert classifier.bar_in_cavity(u.data, "right_hand") == ""
    env.close()


def test_pickling_keeps_object_options():
    from ladder_env.randomization import Randomization
    from models.hrp2 import GRIPPER_PRESETS
    from models.ladder import LadderSpec

    spec = LadderSpec(pitch=0.28, clear_width=0.5, name="custom_pickle")
    env = gym.make("LadderClimb-v0", ladder=spec, gripper=GRIPPER_PRESETS["firm"],
                   randomize=Randomization(ladder=False, sensor_noise=False))
    env.reset(seed=1)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.unwrapped.options == env.unwrapped.options
    assert copy.unwrapped.ladder == spec
    action = env.unwrapped.action_mapping.to_action(env.unwrapped.data.ctrl.copy())
    for _ in range(10):
        a, b = env.step(action), copy.step(action)
        assert np.array_equal(a[0], b[0]) and a[1] == b[1]
