"""The "human" render mode opens a window: tested on a virtual X server (Xvfb, installed by
.ci/run and the README's system packages), in a subprocess so that its OpenGL backend (GLFW) does
not mix with the EGL one of the other tests."""

import os
import shutil
import subprocess
import sys
import time

import pytest

SCRIPT = r"""
import gymnasium as gym, numpy as np
import ladder_env
env = gym.make("LadderClimb-v0", render_mode="human", width=320, height=240)
env.reset(seed=0)
hold = env.unwrapped.action_mapping.to_action(env.unwrapped.data.ctrl.copy())
for _ in range(20):
    env.step(hold)
viewer = env.unwrapped._renderer.viewer
print("VIEWER", type(viewer).__name__, viewer.viewport.width, viewer.viewport.height)
env.close()
"""


@pytest.fixture()
def virtual_display():
    xvfb = shutil.which("Xvfb")
    assert xvfb is not None, "Xvfb is needed for the human render mode test (apt-get install xvfb)"
    display = f":{90 + os.getpid() % 100}"
    server = subprocess.Popen([xvfb, display, "-screen", "0", "800x600x24"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    try:
        yield display
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_human_render_mode_opens_a_window_and_steps(virtual_display):
    env = dict(os.environ, DISPLAY=virtual_display, MUJOCO_GL="glfw")
    result = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    line = next(out for out in result.stdout.splitlines() if out.startswith("VIEWER"))
    _, kind, width, height = line.split()
    assert kind == "WindowViewer"
    assert int(width) > 0 and int(height) > 0
