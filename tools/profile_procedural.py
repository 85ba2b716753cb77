"""Where a step of the procedural env goes, against complex_room's: a JSON record of timed parts.

    python tools/profile_procedural.py --num-envs 65536 --steps 200 --out experiments/results/X.json

Each part is its own jitted `lax.scan` of `--steps` steps of a batch of `--num-envs` envs (random actions, as
`bench env`), timed after a warm-up, median of `--repeats`:

- `complex_room_step`: the fixed scene's auto-resetting batch step (bench env's figure);
- `procedural_step`: the procedural env's auto-resetting batch step (`AutoReset.step_batch`: layouts drawn only
  for the envs that ended);
- `procedural_transition`: the procedural env's step without any reset (`transition` then `observe`, vmapped):
  what the layouts' own geometry costs;
- `procedural_draw_chunk`: only the drawing of one chunk of layouts a step (ceil(envs / 32) `start_state`s,
  vmapped), what `step_batch` pays on every step where at least one env ended;
- `procedural_ended_per_step`: the mean number of envs that ended a step in `procedural_step`'s scan;
- `*_deferred_step`: the same steps with the terminal observation deferred (`AutoReset.deferred`), as the trainer
  steps them (bench env reads every terminal observation);
- `grid_code`: one grid code of every env a step (the procedural grid observation reads two, the agent's and the
  goal's; complex_room's one).

The difference `procedural_step - procedural_transition` is what the resets cost; set beside
`procedural_draw_chunk` it says whether that is the layout generator or the bookkeeping around it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from eden_jax.bench import _device_record
from eden_jax.envs import batch_step, make_env
from eden_jax.envs.wrappers import RESTART_CHUNK_DIVISOR
from eden_jax.gridcode import grid_code


def _timed(fn, carry, repeats: int) -> tuple[float, float, object]:
  """(compile seconds, median seconds of a call, last output) of jitted `fn(carry, key) -> (carry, out)`."""
  run = jax.jit(fn, donate_argnums=0)
  key = jax.random.PRNGKey(1)
  t0 = time.perf_counter()
  compiled = run.lower(carry, key).compile()
  compile_s = time.perf_counter() - t0
  carry, out = compiled(carry, key)
  jax.block_until_ready(out)
  times = []
  for r in range(repeats):
    t0 = time.perf_counter()
    carry, out = compiled(carry, jax.random.fold_in(key, r))
    jax.block_until_ready(out)
    times.append(time.perf_counter() - t0)
  return compile_s, sorted(times)[len(times) // 2], out


def _step_scan(step, n: int, steps: int):
  def rollout(state, key):
    def body(s, k):
      s = step(s, jax.random.uniform(k, (n, 2), minval=-1.0, maxval=1.0))
      return s, jnp.sum(s.done)

    state, ended = jax.lax.scan(body, state, jax.random.split(key, steps))
    return state, ended
  return rollout


def profile(num_envs: int, steps: int, repeats: int) -> dict:
  parts = {}
  key = jax.random.PRNGKey(0)
  for name, scene in (("complex_room_step", "complex_room"), ("procedural_step", "procedural")):
    env = make_env(scene, modality="grid")
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(key, num_envs))
    c, s, ended = _timed(_step_scan(batch_step(env), num_envs, steps), state, repeats)
    parts[name] = {"compile_s": round(c, 3), "seconds": s, "ms_per_step": 1e3 * s / steps}
    deferred = env.deferred()
    state = jax.jit(jax.vmap(deferred.reset))(jax.random.split(key, num_envs))
    c, s, _ = _timed(_step_scan(batch_step(deferred), num_envs, steps), state, repeats)
    parts[f"{scene}_deferred_step"] = {"compile_s": round(c, 3), "seconds": s, "ms_per_step": 1e3 * s / steps}
    if scene == "procedural":
      parts["procedural_ended_per_step"] = float(jnp.mean(ended))
      inner = env.unwrapped
      state = jax.jit(jax.vmap(inner.reset))(jax.random.split(key, num_envs))
      step = jax.vmap(lambda st, a: inner.observe(inner.transition(st, a)))
      c, s, _ = _timed(_step_scan(step, num_envs, steps), state, repeats)
      parts["procedural_transition"] = {"compile_s": round(c, 3), "seconds": s, "ms_per_step": 1e3 * s / steps}
      chunk = -(-num_envs // RESTART_CHUNK_DIVISOR)

      def draws(acc, k):
        def body(a, kk):
          fresh = jax.vmap(inner.start_state)(jax.random.split(kk, chunk))
          return a + jnp.sum(fresh.info["layout"].walls[:, :, 0]), None
        acc, _ = jax.lax.scan(body, acc, jax.random.split(k, steps))
        return acc, acc

      c, s, _ = _timed(draws, jnp.zeros(()), repeats)
      parts["procedural_draw_chunk"] = {"compile_s": round(c, 3), "seconds": s, "ms_per_step": 1e3 * s / steps,
                                        "chunk": chunk}
      cells = inner.cells

      def codes(acc, k):
        def body(a, kk):
          return a + jnp.sum(grid_code(jax.random.uniform(kk, (num_envs, 2)), cells)), None
        acc, _ = jax.lax.scan(body, acc, jax.random.split(k, steps))
        return acc, acc

      c, s, _ = _timed(codes, jnp.zeros(()), repeats)
      parts["grid_code"] = {"compile_s": round(c, 3), "seconds": s, "ms_per_step": 1e3 * s / steps}
  ratio = parts["procedural_step"]["seconds"] / parts["complex_room_step"]["seconds"]
  deferred = parts["procedural_deferred_step"]["seconds"] / parts["complex_room_deferred_step"]["seconds"]
  return {"bench": "profile_procedural", "num_envs": num_envs, "scan_steps": steps, "repeats": repeats,
          "parts": parts, "procedural_over_complex_room": ratio, "deferred_procedural_over_complex_room": deferred,
          **_device_record()}


def main(argv=None) -> None:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--num-envs", type=int, default=4096)
  p.add_argument("--steps", type=int, default=200)
  p.add_argument("--repeats", type=int, default=3)
  p.add_argument("--out", type=Path, required=True)
  a = p.parse_args(argv)
  rec = profile(a.num_envs, a.steps, a.repeats)
  a.out.parent.mkdir(parents=True, exist_ok=True)
  a.out.write_text(json.dumps(rec, indent=1) + "\n")
  for k, v in rec["parts"].items():
    print(k, v)
  print(f"procedural / complex_room: {rec['procedural_over_complex_room']:.2f}x (deferred terminal observation "
        f"{rec['deferred_procedural_over_complex_room']:.2f}x) on {rec['device']}")


if __name__ == "__main__":
  main()
