"""Shared fixtures of the environment tests (tests/test_envs.py)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; osmesa does not work here

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import ladder_env  # noqa: E402
from models.hrp2 import GRIPPER_JOINTS, SERVO_JOINTS  # noqa: E402

ALL_ENV_IDS = tuple(ladder_env.ENV_IDS)


@pytest.fixture(params=ALL_ENV_IDS)
def env_id(request) -> str:
    """Every registered id."""
    return request.param


@pytest.fixture
def make_env():
    """``make_env(id, **options)``: ``gym.make`` whose environments are closed after the test."""
    made = []

    def make(env_id: str, **options):
        env = gym.make(env_id, **options)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()


def hold_action(env) -> np.ndarray:
    """The action that holds the servo targets the episode started with (after ``reset``):
    half-sitting on the floor, the on-ladder posture with the clamps shut for the descent."""
    unwrapped = env.unwrapped
    return unwrapped.action_mapping.to_action(unwrapped.data.ctrl.copy())


def small_actions(env, n: int, seed: int = 0, scale: float = 0.02) -> np.ndarray:
    """``n`` actions near ``hold_action`` (call after ``reset``), from a fixed generator. The
    clamp jaws keep their start command (noise there loosens the descent's grasp)."""
    rng = np.random.default_rng(seed)
    noise = rng.uniform(-1.0, 1.0, size=(n, env.action_space.shape[0]))
    noise[:, [SERVO_JOINTS.index(jaw) for jaw in GRIPPER_JOINTS]] = 0.0
    return np.clip(hold_action(env) + scale * noise, -1.0, 1.0).astype(np.float32)


def assert_same(a, b, path: str = "info") -> None:
    """Recursive, exact equality of observations / infos (arrays with ``array_equal``)."""
    if isinstance(a, dict):
        assert isinstance(b, dict), f"{path}: {type(b)} is not a dict"
        assert a.keys() == b.keys(), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{path}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b), f"{path}: {type(a)} != {type(b)}"
        assert len(a) == len(b), f"{path}: lengths {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), f"{path}: {type(b)} is not an array"
        assert a.dtype == b.dtype and a.shape == b.shape, f"{path}: {a.dtype}{a.shape} != " \
                                                          f"{b.dtype}{b.shape}"
        assert np.array_equal(a, b), f"{path}: arrays differ: {a} != {b}"
    else:
        assert type(a) is type(b), f"{path}: {type(a)} != {type(b)}"
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.fixture
def helpers():
    """The helper functions above, for the test modules."""

    class Helpers:
        hold_action = staticmethod(hold_action)
        small_actions = staticmethod(small_actions)
        assert_same = staticmethod(assert_same)

    return Helpers
