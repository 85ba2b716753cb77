"""Random-policy rollouts in every MiniWorld-tier room, with episode statistics.

``python -m eden_jax.demo`` (the README's first command until the trainer
lands) steps N envs per scene with uniformly random accelerations inside one
jitted `lax.scan`, and prints what the finished episodes looked like.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from eden_jax.envs import make_env


def random_rollout(scene: str, num_envs: int, steps: int, seed: int) -> dict:
  """Statistics of the episodes that finish within `steps` steps of `num_envs` envs."""
  env = make_env(scene, modality="grid", lidar=True)

  @jax.jit
  def run(key):
    k_reset, k_act = jax.random.split(key)
    state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
    zeros = jnp.zeros(num_envs)
    stats = {"episodes": zeros, "successes": zeros, "return": zeros, "steps": zeros, "path": zeros,
             "collisions": zeros}

    def body(carry, k):
      s, ep_ret, st = carry
      a = jax.random.uniform(k, (num_envs, 2), minval=-1.0, maxval=1.0)
      s = jax.vmap(env.step)(s, a)
      ep_ret = ep_ret + s.reward
      d = s.done
      end = s.info["episode_end"]
      st = {
          "episodes": st["episodes"] + d,
          "successes": st["successes"] + d * s.metrics["success"],
          "return": st["return"] + d * ep_ret,
          "steps": st["steps"] + d * end["steps"],
          "path": st["path"] + d * end["path_length"],
          "collisions": st["collisions"] + s.metrics["collision"],
      }
      return (s, ep_ret * (1 - d), st), None

    (_, _, st), _ = jax.lax.scan(body, (state, zeros, stats), jax.random.split(k_act, steps))
    return jax.tree.map(jnp.sum, st)

  t0 = time.perf_counter()
  st = jax.device_get(run(jax.random.PRNGKey(seed)))
  elapsed = time.perf_counter() - t0
  n = max(float(st["episodes"]), 1.0)
  return {
      "scene": scene,
      "episodes": int(st["episodes"]),
      "success_rate": float(st["successes"]) / n,
      "mean_return": float(st["return"]) / n,
      "mean_steps": float(st["steps"]) / n,
      "mean_path_length_m": float(st["path"]) / n,
      "collisions_per_step": float(st["collisions"]) / (num_envs * steps),
      "seconds_incl_compile": elapsed,
  }


def main(argv: list[str] | None = None) -> None:
  p = argparse.ArgumentParser(prog="python -m eden_jax.demo", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--num-envs", type=int, default=64, help="envs per scene")
  p.add_argument("--steps", type=int, default=2000, help="steps per env")
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--scenes", nargs="+", default=["open_room", "complex_room"])
  args = p.parse_args(argv)
  if args.num_envs < 1 or args.steps < 1:
    p.error("--num-envs and --steps must be >= 1")
  print(f"random policy, {args.num_envs} envs x {args.steps} steps per scene on {jax.devices()[0].device_kind}")
  print(f"{'scene':<14}{'episodes':>9}{'success':>9}{'return':>9}{'steps':>8}{'path m':>8}{'coll/step':>10}{'s':>7}")
  for scene in args.scenes:
    r = random_rollout(scene, args.num_envs, args.steps, args.seed)
    print(f"{r['scene']:<14}{r['episodes']:>9d}{r['success_rate']:>9.3f}{r['mean_return']:>9.3f}"
          f"{r['mean_steps']:>8.1f}{r['mean_path_length_m']:>8.2f}{r['collisions_per_step']:>10.3f}"
          f"{r['seconds_incl_compile']:>7.1f}")


if __name__ == "__main__":
  main()
