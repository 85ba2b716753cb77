"""mujoco.mjx imported once with its "Failed to import warp" notes kept out of users' output (eden_jax uses MJX's
JAX backend only, and mjx prints them whenever Warp is absent). Every package that can be entered first and imports
brax or mjx imports this before them (envs, networks, ppo); `import eden_jax` itself imports nothing heavy."""

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
  from mujoco import mjx  # noqa: F401
