"""Encoder datasets: windows of encoder inputs and ground-truth targets, collected in the env.

A dataset is one ``.npz`` file with

* ``inputs`` [N, T, 40]: the `landmarks` modality (38 landmark features + velocity);
* ``targets`` [N, T, 74]: the ground-truth grid code (72) and [sin, cos] heading;
* ``starts`` [N, T]: 1 where step t is an episode's first step (always at t = 0),
  i.e. where the encoder's carry is reset to the paper's h0 from targets[:, t];
* ``poses`` [N, T, 3]: x, y, theta (for analysis);
* ``meta``: JSON (scene, window length, counts per source, eden_jax version).

Windows are cut from auto-resetting envs, so one window may span several
episodes; `starts` marks where each begins. `load_dataset` checks the file
against the scene it is used with and fails with a message naming the file.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import eden_jax
from eden_jax.envs import batch_step, make_env

KEYS = ("inputs", "targets", "starts", "poses")


class DatasetError(ValueError):
  """A dataset file that cannot be used; the message names the file and the problem."""


def collect(scene: str, num_windows: int, length: int, key: jax.Array, policy=None, max_steps: int | None = 400,
            batch: int = 256, modality: str = "grid", lidar: bool = False, policy_carry=None,
            env_options: dict | None = None) -> dict:
  """Windows of `length` steps from `num_windows` envs driven by `policy`.

  `policy(obs, key) -> action` for a memoryless policy; with `policy_carry(n)` (the initial carry of n envs)
  a recurrent one, `policy(carry, obs, start, key) -> (carry, action)`, `start` [n] marking episode starts.
  It sees the env's observation of `modality` (+ LiDAR): the input of the policy that drives it; None means
  uniformly random accelerations (the paper's random agent). `env_options`: more `make_env` options (the
  run's sensor settings, the physics tier's robot: `eden_jax.ppo.build.env_options`); `max_steps` None: the
  scene's.
  """
  if num_windows <= 0 or length <= 0:
    raise ValueError(f"num_windows and length must be positive, got {num_windows}, {length}")
  batch = min(batch, num_windows)
  env = make_env(scene, modality=modality, lidar=lidar, max_steps=max_steps,
                 extra_sensors=("landmarks", "velocity", "grid", "head_direction"), **(env_options or {}))

  @jax.jit
  def run(k):
    k_reset, k_steps = jax.random.split(k)
    state = jax.vmap(env.reset)(jax.random.split(k_reset, batch))

    def record(s):
      sens = s.info["sensors"]
      return (jnp.concatenate([sens["landmarks"], sens["velocity"]], -1),
              jnp.concatenate([sens["grid"], sens["head_direction"]], -1), s.info["pose"])

    def body(carry, k):
      s, start, pc = carry
      x, y, pose = record(s)
      if policy is None:
        a = jax.random.uniform(k, (batch, 2), minval=-1.0, maxval=1.0)
      elif policy_carry is None:
        a = policy(s.obs, k)
      else:
        pc, a = policy(pc, s.obs, start, k)
      s2 = batch_step(env)(s, a)
      return (s2, s2.done, pc), (x, y, start, pose)

    pc0 = None if policy_carry is None else policy_carry(batch)
    _, (x, y, st, pose) = jax.lax.scan(body, (state, jnp.ones(batch), pc0), jax.random.split(k_steps, length))
    sw = lambda a: jnp.swapaxes(a, 0, 1)  # [T, B, ...] -> [B, T, ...]
    return sw(x), sw(y), sw(st), sw(pose)

  parts = []
  for i in range(-(-num_windows // batch)):
    parts.append(jax.device_get(run(jax.random.fold_in(key, i))))
  out = {k: np.concatenate([p[j] for p in parts])[:num_windows] for j, k in enumerate(KEYS)}
  out["starts"] = out["starts"].astype(np.uint8)
  return out


def save_dataset(path: str | Path, parts: dict[str, dict], scene: str) -> Path:
  """Writes the windows of every source ({'random': windows, 'policy': windows}) into one file."""
  path = Path(path)
  arrays = {k: np.concatenate([p[k] for p in parts.values()]) for k in KEYS}
  meta = {"scene": scene, "length": int(arrays["inputs"].shape[1]), "windows": int(arrays["inputs"].shape[0]),
          "sources": {name: int(p["inputs"].shape[0]) for name, p in parts.items()},
          "eden_jax": eden_jax.__version__}
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = path.with_suffix(".tmp.npz")
  np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)
  tmp.replace(path)  # a killed collection never leaves a half-written dataset under the final name
  return path


def load_dataset(path: str | Path, scene: str, input_size: int = 40, target_size: int = 74) -> tuple[dict, dict]:
  """(arrays, meta) of a dataset collected in `scene`; DatasetError naming the file otherwise."""
  path = Path(path)
  if not path.is_file():
    raise DatasetError(f"dataset {path} does not exist")
  try:
    with np.load(path) as f:
      arrays = {k: f[k] for k in (*KEYS, "meta")}
  except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
    raise DatasetError(f"dataset {path} is truncated or not an .npz file ({e})") from None
  except KeyError as e:
    raise DatasetError(f"dataset {path} lacks the array {e}") from None
  meta = json.loads(str(arrays.pop("meta")))
  if Path(meta.get("scene", "")).stem != Path(scene).stem:
    raise DatasetError(f"dataset {path} was collected in {meta.get('scene')!r}, not in {scene!r}")
  n, t = arrays["inputs"].shape[:2]
  expect = {"inputs": (n, t, input_size), "targets": (n, t, target_size), "starts": (n, t), "poses": (n, t, 3)}
  for k, shape in expect.items():
    if arrays[k].shape != shape:
      raise DatasetError(f"dataset {path}: {k} has shape {arrays[k].shape}, expected {shape}")
  if not np.all(arrays["starts"][:, 0] == 1):
    raise DatasetError(f"dataset {path}: every window must start an episode (starts[:, 0] == 1)")
  return arrays, meta
