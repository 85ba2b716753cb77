"""eden_jax: EDEN grid-cell navigation (env, sensors, PPO) as one XLA program."""

import contextlib as _contextlib
import io as _io
import os as _os

# mujoco picks its OpenGL backend (for mujoco.Renderer: videos, tests) when imported. Without a display the
# default (GLFW) cannot open a context, so a headless machine gets EGL unless MUJOCO_GL says otherwise
# (osmesa: a CPU machine with libOSMesa).
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
  _os.environ["MUJOCO_GL"] = "egl"

# mujoco.mjx prints "Failed to import warp" when its optional Warp backend is
# absent; we use the JAX backend only, so keep that out of users' output.
with _contextlib.redirect_stdout(_io.StringIO()):
  from mujoco import mjx as _mjx  # noqa: F401

from eden_jax.envs import EnvConfig, make_env  # noqa: E402
from eden_jax.scenes import list_scenes, load_scene  # noqa: E402

__version__ = "0.1.0"
__all__ = ["EnvConfig", "list_scenes", "load_scene", "make_env"]
