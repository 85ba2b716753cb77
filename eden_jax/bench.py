"""Throughput benchmarks: ``python -m eden_jax.bench env --scene complex_room --num-envs 256``.

Each benchmark times a jitted program after compiling it (compile time is
reported apart), repeats it, and writes one JSON record (device, versions,
settings, steps/s) to ``--out`` (default: experiments/results/).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

import eden_jax
from eden_jax.envs import SENSOR_NAMES, make_env

ALL_SENSORS = tuple(n for n in SENSOR_NAMES)


def _device_record() -> dict:
  dev = jax.devices()[0]
  import brax
  import flax
  import mujoco

  return {
      "device": dev.device_kind,
      "platform": dev.platform,
      "num_devices": jax.device_count(),
      "host": platform.node(),
      "cpu_count": __import__("os").cpu_count(),
      "versions": {
          "eden_jax": eden_jax.__version__,
          "jax": jax.__version__,
          "mujoco": mujoco.__version__,
          "brax": brax.__version__,
          "flax": flax.__version__,
          "python": sys.version.split()[0],
      },
  }


def bench_env(scene: str, num_envs: int, steps: int, modality: str, sensors: str, lidar: bool,
              repeats: int, seed: int = 0) -> dict:
  """Env steps/s of a jitted `lax.scan` of `steps` vmapped steps with random actions."""
  extra = tuple(n for n in ALL_SENSORS if n != "velocity") if sensors == "all" else ()
  env = make_env(scene, modality=modality, lidar=lidar, extra_sensors=extra)

  def rollout(state, key):
    def body(carry, k):
      s, ret = carry
      a = jax.random.uniform(k, (num_envs, 2), minval=-1.0, maxval=1.0)
      s = jax.vmap(env.step)(s, a)
      return (s, ret + s.reward), None

    (state, ret), _ = jax.lax.scan(body, (state, jnp.zeros(num_envs)), jax.random.split(key, steps))
    return state, ret

  reset = jax.jit(jax.vmap(env.reset))
  run = jax.jit(rollout, donate_argnums=0)
  key = jax.random.PRNGKey(seed)
  state = reset(jax.random.split(key, num_envs))
  t0 = time.perf_counter()
  compiled = run.lower(state, key).compile()
  compile_s = time.perf_counter() - t0
  state, ret = compiled(state, key)  # warm-up
  jax.block_until_ready(ret)
  times = []
  for r in range(repeats):
    t0 = time.perf_counter()
    state, ret = compiled(state, jax.random.fold_in(key, r))
    jax.block_until_ready(ret)
    times.append(time.perf_counter() - t0)
  if not bool(jnp.all(jnp.isfinite(ret))):
    raise RuntimeError("non-finite returns in the benchmark rollout")
  best = min(times)
  med = sorted(times)[len(times) // 2]
  return {
      "bench": "env",
      "scene": scene,
      "modality": modality,
      "lidar": lidar,
      "sensors": "all (grid, head_direction, position, detector, landmarks, lidar)" if sensors == "all" else modality,
      "num_envs": num_envs,
      "scan_steps": steps,
      "repeats": repeats,
      "compile_s": round(compile_s, 3),
      "seconds_median": med,
      "steps_per_s_median": num_envs * steps / med,
      "steps_per_s_best": num_envs * steps / best,
      **_device_record(),
  }


def main(argv: list[str] | None = None) -> None:
  p = argparse.ArgumentParser(prog="python -m eden_jax.bench", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  sub = p.add_subparsers(dest="what", required=True)
  e = sub.add_parser("env", help="env steps/s (random actions, jitted scan of vmapped steps)")
  e.add_argument("--scene", default="complex_room")
  e.add_argument("--num-envs", type=int, nargs="+", default=[256], help="one or more batch sizes")
  e.add_argument("--steps", type=int, default=400, help="steps per timed scan")
  e.add_argument("--modality", default="grid")
  e.add_argument("--lidar", action="store_true", help="LiDAR in the observation")
  e.add_argument("--sensors", choices=("modality", "all"), default="modality",
                 help="'all': also compute every other sensor each step (into info)")
  e.add_argument("--repeats", type=int, default=5)
  e.add_argument("--out", type=Path, default=None, help="JSON file (default: experiments/results/bench_env_<device>.json)")
  args = p.parse_args(argv)

  if args.what == "env":
    records = []
    for n in args.num_envs:
      if n < 1:
        p.error(f"--num-envs must be >= 1, got {n}")
      rec = bench_env(args.scene, n, args.steps, args.modality, args.sensors, args.lidar, args.repeats)
      records.append(rec)
      print(f"{rec['device']}: {args.scene} {args.modality} sensors={args.sensors} N={n}: "
            f"{rec['steps_per_s_median']:,.0f} steps/s (compile {rec['compile_s']:.1f} s)", flush=True)
    r0 = records[0]
    device = f"cpu-{r0['cpu_count']}core" if r0["platform"] == "cpu" else r0["device"].replace(" ", "_")
    out = args.out or Path("experiments/results") / f"bench_env_{args.scene}_{args.sensors}_{device}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(records, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
  main()
