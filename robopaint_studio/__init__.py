"""robopaint_studio: glove demonstrations to robot training data."""

import os

# MuJoCo picks its OpenGL platform when it is first imported (anywhere: models, the robot scene, renders):
# headless EGL unless the user chose another backend.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
