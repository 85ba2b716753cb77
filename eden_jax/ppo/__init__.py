"""PPO for EDEN: the config (`config`), the jitted trainer (`training`), its losses, hyper-parameters as program
arguments (`hparams`), checkpoints, the device layout (`distribute`) and `build` (a config's env and trainer)."""

from eden_jax import _mjx  # noqa: F401 (mjx without its Warp notes, before brax imports it)
