"""Robot and ladder models: the HRP-2 MJCF (shared by MuJoCo and pinocchio) and the ladder generator."""

import os

# dm_control (which composes the scenes) imports a GLFW renderer that warns on a machine without a
# display; headless, MuJoCo's EGL backend is the one that works, so make it the default there.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
