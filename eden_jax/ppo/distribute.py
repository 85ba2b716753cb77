"""Data-parallel training over the devices of a host (or of several hosts): sharded `jit` on a device mesh.

One code path: the training program is the same jitted function whatever the device count; only the
shardings of its input and output TrainState change, and XLA (GSPMD) partitions the program and inserts
the collectives (the gradient and statistics all-reduces, the gathers of the shuffled minibatches). A
single device is a mesh of one. The minibatches of the PPO update are constrained to stay split over the
devices (`Trainer._rows_sharded`), so each device computes its share. Two layouts, `RunConfig.shard`:

- ``envs``: every seed's envs are split over the devices (env state, rollout, minibatch rows sharded on
  the env axis); parameters, optimizer and normalizer state are replicated and their updates averaged
  across devices inside the iteration. The result equals one device's with the same global batch and
  seed, to float tolerance (reductions run in another order), because jax's random numbers do not
  depend on the sharding (``jax_threefry_partitionable``, on by default).
- ``seeds``: whole seeds go to different devices (the stacked seed axis is sharded); nothing is
  communicated during training.

Several hosts: start one process per host with ``jax.distributed.initialize()`` before anything else
(see the README); `jax.devices()` then lists every host's devices and the mesh spans them. Checkpoints
are written once (orbax coordinates the hosts) and hold whole arrays, so a run restores on any device
count.
"""

from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

AXIS = "data"
LAYOUTS = ("envs", "seeds")


class DistributeError(ValueError):
  """A device layout that cannot hold the run; the message names the numbers."""


def check_layout(num_envs: int, num_seeds: int, devices: int, layout: str) -> None:
  """Raises DistributeError unless `devices` devices can split the run by `layout`."""
  if layout not in LAYOUTS:
    raise DistributeError(f"unknown shard layout {layout!r}; choose {' or '.join(LAYOUTS)}")
  if devices < 1:
    raise DistributeError(f"devices must be >= 1 (or 0: all), got {devices}")
  if layout == "envs" and num_envs % devices:
    raise DistributeError(f"num-envs {num_envs} does not split evenly over {devices} devices (shard envs): "
                          f"choose num-envs a multiple of {devices}")
  if layout == "seeds" and num_seeds % devices:
    raise DistributeError(f"num-seeds {num_seeds} does not split evenly over {devices} devices (shard seeds): "
                          f"choose num-seeds a multiple of {devices}")


def device_count(requested: int) -> int:
  """The devices a run uses: `requested`, or all of them for 0; DistributeError if there are fewer."""
  available = jax.device_count()
  n = available if requested == 0 else requested
  if n > available:
    raise DistributeError(f"{n} devices requested but {available} available ({jax.devices()[0].platform}; on a "
                          "CPU, XLA_FLAGS=--xla_force_host_platform_device_count=N makes N)")
  return n


def make_mesh(devices: int) -> Mesh:
  """A 1-d mesh over the first `devices` devices."""
  return Mesh(np.asarray(jax.devices()[:devices]), (AXIS,))


def state_sharding(ts, mesh: Mesh, layout: str):
  """NamedShardings for a stacked TrainState (seed axis first): see the module docstring."""
  rep = NamedSharding(mesh, P())
  if layout == "seeds":
    return jax.tree.map(lambda _: NamedSharding(mesh, P(AXIS)), ts)
  env_axis = NamedSharding(mesh, P(None, AXIS))  # [seeds, envs, ...]
  per_env = lambda tree: jax.tree.map(lambda _: env_axis, tree)
  out = jax.tree.map(lambda _: rep, ts)
  out = out.replace(env_state=per_env(ts.env_state), episode_return=per_env(ts.episode_return),
                    policy_carry=per_env(ts.policy_carry))
  if ts.encoder is not None:
    out = out.replace(encoder=out.encoder.replace(carry=per_env(ts.encoder.carry)))
  return out


def place(ts, sharding):
  """`ts` put onto the mesh with `sharding` (from host arrays, a restored checkpoint, or another mesh)."""
  return jax.device_put(ts, sharding)
