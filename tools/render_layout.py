"""Does the camera's per-pixel reduction over boxes run faster box-major? A JSON record of both layouts, alternated.

    python tools/render_layout.py --scene complex_room --num-envs 4096 --out X.json

The image modality's GPU profile (tools/profile_train.py, H200, fast preset, 4,096 envs) spends 49 % of the device
time in one reduce fusion, 6.3 ms a step: `envs.camera.Caster.render_ids`'s argmin over the scene's boxes (33 in
complex_room) for every pixel, laid out [H, W, B], so that each pixel reduces a row of 33 contiguous values (a
"row reduction" of a tiny row on a GPU). This script holds the same computation laid out [B, H, W] (the reduction
over the leading axis: each pixel's thread walks the boxes, its neighbours reading beside it) as an experiment, not
as library code: it checks that both give the same ids and shades at `--poses` random poses, then times each in a
jitted scan of vmapped renders (as `bench render`), the two alternated over `--rounds`. On the 2-core CPU the
box-major layout was exact and 2.6x slower (465 against 1,217 frames/s at 64 envs), so the library keeps the
box-minor one unless a GPU says otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np


def box_major_render_ids(caster, pose, boxes):
  """`Caster.render_ids` with the per-pixel arrays laid out [B, H, W] (the same numbers)."""
  from eden_jax.envs.camera import CEILING, FLOOR

  t_in, t_out, x_face = caster._footprints(pose, boxes)  # [W, B]
  t_in = jnp.maximum(t_in, 1e-6)
  k = (caster._v * caster._tan_v)[None, :, None]  # [1, H, 1]
  h = caster.camera_height
  flat = jnp.abs(k) < 1e-9
  ks = jnp.where(flat, 1.0, k)
  zlo, zhi = boxes.zlo[:, None, None], boxes.zhi[:, None, None]
  za, zb = (zlo - h) / ks, (zhi - h) / ks  # [B, H, 1]
  in_height = (zlo <= h) & (h <= zhi)
  a = jnp.where(flat, jnp.where(in_height, -jnp.inf, jnp.inf), jnp.minimum(za, zb))
  b = jnp.where(flat, jnp.where(in_height, jnp.inf, -jnp.inf), jnp.maximum(za, zb))
  enter = jnp.maximum(t_in.T[:, None, :], a)  # [B, H, W]
  leave = jnp.minimum(t_out.T[:, None, :], b)
  depth = jnp.where((enter <= leave) & boxes.mask[:, None, None], enter, jnp.inf)
  idx = jnp.argmin(depth, axis=0)  # [H, W]
  nearest = jnp.min(depth, axis=0)
  seen = jnp.isfinite(nearest)
  ids = jnp.where(seen, idx, jnp.where((caster._v > 0)[:, None], CEILING, FLOOR))
  cols = jnp.arange(t_in.shape[0])[None, :]
  shade = jnp.where(t_in[cols, idx] >= nearest, x_face[cols, idx].astype(jnp.int32), 2)
  return ids, jnp.where(seen, shade, 0)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--scene", default="complex_room")
  p.add_argument("--num-envs", type=int, default=None, help="default: the fast preset's for this backend (GPU 4,096, CPU 64)")
  p.add_argument("--frames", type=int, default=8, help="renders per env in one timed call")
  p.add_argument("--rounds", type=int, default=3, help="each layout timed this many times, alternated")
  p.add_argument("--poses", type=int, default=2000, help="random poses the two layouts are compared at")
  p.add_argument("--out", type=Path, required=True)
  args = p.parse_args(argv)
  if min(args.frames, args.rounds, args.poses) < 1 or (args.num_envs is not None and args.num_envs < 1):
    p.error("--num-envs, --frames, --rounds and --poses must be positive")

  import eden_jax
  from eden_jax.bench import _device_record
  from eden_jax.envs import make_env
  from eden_jax.envs.camera import Camera

  env = make_env(args.scene, auto_reset=False)
  cam = Camera(env.scene)
  n = args.num_envs or eden_jax.preset("fast", scene=args.scene, modality="image").ppo.num_envs  # the image bench's
  layouts = {"box_minor (the library's)": lambda q: cam.caster.render_ids(q, cam.boxes),
             "box_major": lambda q: box_major_render_ids(cam.caster, q, cam.boxes)}
  start = lambda k: env.start_state(k).info["pose"]
  poses = jax.jit(jax.vmap(start))(jax.random.split(jax.random.PRNGKey(0), args.poses))
  got = {name: jax.device_get(jax.jit(jax.vmap(f))(poses)) for name, f in layouts.items()}
  (ids0, sh0), (ids1, sh1) = got.values()
  same = {"poses": args.poses, "ids_differ": int(np.sum(ids0 != ids1)), "shades_differ": int(np.sum(sh0 != sh1))}

  def program(f):
    def run(poses, key):
      def body(acc, k):
        q = poses + jax.random.normal(k, poses.shape) * jnp.array([0.0, 0.0, 0.3])  # turn on the spot
        ids, shade = jax.vmap(f)(q)
        return acc + jnp.sum(ids[:, ::17, ::17]) + jnp.sum(shade[:, ::17, ::17]), None  # every frame live
      return jax.lax.scan(body, jnp.zeros((), jnp.int32), jax.random.split(key, args.frames))[0]
    return jax.jit(run)

  batch = jax.jit(jax.vmap(start))(jax.random.split(jax.random.PRNGKey(1), n))
  compiled, compile_s = {}, {}
  for name, f in layouts.items():
    t0 = time.perf_counter()
    compiled[name] = program(f).lower(batch, jax.random.PRNGKey(2)).compile()
    compile_s[name] = time.perf_counter() - t0
    jax.block_until_ready(compiled[name](batch, jax.random.PRNGKey(2)))
  rates = {name: [] for name in layouts}
  for r in range(args.rounds):
    for name in layouts:
      t0 = time.perf_counter()
      jax.block_until_ready(compiled[name](batch, jax.random.PRNGKey(3 + r)))
      rates[name].append(n * args.frames / (time.perf_counter() - t0))
  rec = {"what": "envs.camera's per-pixel argmin over boxes laid out [H, W, B] (the library's) against [B, H, W], "
                 "each a jitted scan of vmapped render_ids, alternated round by round",
         "scene": args.scene, "boxes": int(cam.boxes.centre.shape[0]), "num_envs": n, "frames": args.frames,
         "same_result": same, "compile_s": compile_s, "frames_per_s": rates,
         "median_frames_per_s": {k: float(np.median(v)) for k, v in rates.items()}, **_device_record()}
  args.out.parent.mkdir(parents=True, exist_ok=True)
  args.out.write_text(json.dumps(rec, indent=1))
  print(f"{rec['device']}: " + ", ".join(f"{k} {v:,.0f} frames/s" for k, v in rec["median_frames_per_s"].items())
        + f"; ids differ at {same['ids_differ']} of {args.poses} x {ids0[0].size} pixels")
  return 0 if same["ids_differ"] == same["shades_differ"] == 0 else 1


if __name__ == "__main__":
  sys.exit(main())
