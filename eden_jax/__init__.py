"""eden_jax: EDEN grid-cell navigation (env, sensors, PPO) as one XLA program."""

import os as _os

# mujoco picks its OpenGL backend (for mujoco.Renderer: videos, tests) when imported. Without a display the
# default (GLFW) cannot open a context, so a headless machine gets EGL, or OSMesa where only that library is
# installed, unless MUJOCO_GL says otherwise. Where neither library exists (a bare GPU image) MUJOCO_GL stays
# unset: training works, and only rendering fails, with mujoco's own error.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
  import ctypes as _ctypes
  import ctypes.util as _cutil

  for _lib, _backend in (("EGL", "egl"), ("OSMesa", "osmesa")):
    try:
      _ctypes.CDLL(_cutil.find_library(_lib) or f"lib{_lib}.so")
    except OSError:
      continue
    _os.environ["MUJOCO_GL"] = _backend
    break

__version__ = "0.1.0"
__all__ = ["EnvConfig", "TrainResult", "analyze_encoder", "collect_dataset", "evaluate", "evaluate_dropin",
           "list_scenes", "load_run", "load_scene", "make_env", "preset", "resume_config", "train", "train_encoder"]

# Everything is imported on first use, so that `import eden_jax` costs nothing and `eden_jax.deploy` (numpy and
# onnxruntime only) imports on a robot without JAX. The envs and scenes, and the API (eden_jax.api). `train` and
# `evaluate` are the CLIs' modules, callable as the API's functions.
_API = {"EnvConfig": "eden_jax.envs", "make_env": "eden_jax.envs", "list_scenes": "eden_jax.scenes",
        "load_scene": "eden_jax.scenes", "preset": "eden_jax.api", "load_run": "eden_jax.api", "TrainResult": "eden_jax.api",
        "resume_config": "eden_jax.api",
        "ConfigError": "eden_jax.api", "RunError": "eden_jax.api", "RunInUse": "eden_jax.api", "train": None, "evaluate": None,
        **{n: "eden_jax.encoder_pipeline" for n in ("collect_dataset", "train_encoder", "evaluate_dropin",
                                                    "analyze_encoder")}}


def __getattr__(name):
  if name in _API:
    import importlib

    if _API[name] is None:
      return importlib.import_module(f"eden_jax.{name}")
    return getattr(importlib.import_module(_API[name]), name)
  raise AttributeError(f"module 'eden_jax' has no attribute {name!r}")
