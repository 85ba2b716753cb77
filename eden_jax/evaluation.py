"""Evaluation the paper's way, and better: the episode runner and the record (``eden_jax.evaluate(run)`` and
``python -m eden_jax.evaluate RUN_DIR`` call it).

1,000 episodes (by default) run side by side, one per env, each from a fresh
random start, with the deterministic policy (the tanh of the Gaussian's mean)
unless `--stochastic` (`--name eval_stochastic` keeps such a record beside the
deterministic one). Per seed, `eval.json` holds

* success_rate (Wilson 95 % interval), mean_reward (episode return), mean_steps
  (all episodes) and mean_steps_success;
* normalized_steps: the paper's distance-normalized steps, steps / sum_i
  |p0 - D_i|_1 over the scene's doors D_i (no doors: |p0 - goal|_1), over the
  successful episodes;
* spl: success * l / max(p, l), l the shortest collision-free path from the
  start into the goal disc (`eden_jax.scenes.shortest_path`), p the path length
  travelled;
* success_by_shortest_path: the success rate (Wilson interval, episode count)
  of the starts in each band of shortest-path length (0-2, 2-4, 4-6, 6-8,
  8-12, 12+ m): in a complex scene it tells a policy that solves the goal's
  own room from one that finds the way round the walls;

each with a 95 % interval (normal approximation for means), and a PNG of
sample trajectories over the floorplan. The evaluation starts come from
`eval_key(seed)`, the key the end of a training run uses, so that
``python -m eden_jax.evaluate RUN_DIR`` on a finished run recomputes its
eval.json episode for episode (`--seed` draws other starts).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from eden_jax.analysis.floorplan import plot_layout_trajectories, plot_trajectories
from eden_jax.atomic_write import write_atomic
from eden_jax.scenes import Scene, load_scene
from eden_jax.scenes.shortest_path import shortest_path_length

# Band edges (m) of success_by_shortest_path; the last band is open.
SHORTEST_PATH_BANDS_M = (0.0, 2.0, 4.0, 6.0, 8.0, 12.0)
EVAL_SEED_OFFSET = 1_000_003  # eval starts: PRNGKey(run seed + this), the same in train and evaluate


def eval_key(run_seed: int) -> jax.Array:
  """The key of a run's evaluation starts (seed i of a multi-seed run folds in i)."""
  return jax.random.PRNGKey(run_seed + EVAL_SEED_OFFSET)


def evaluation_env(trainer):
  """The env a run is tested in: the one it trained in, or for procedural layouts the same env drawing from the
  held-out layout stream (`eden_jax.scenes.procedural.draw_layout_id`): a zero-shot test on layouts never trained
  on."""
  env = trainer.env.unwrapped
  return env.with_layout_stream("held_out") if hasattr(env, "with_layout_stream") else env


def make_episode_runner(trainer, episodes: int, num_trajectories: int = 8, deterministic: bool = True,
                        reader=None, env=None):
  """A jitted fn(params, normalizer, key, encoder_params=None) -> per-episode arrays for one seed.

  With `reader` (an `eden_jax.encoder.online.EncoderReader`) the policy reads
  the encoder's predicted code instead of the ground truth, the encoder's carry
  stepped per env from the paper's h0; `encoder_params` are its parameters.
  `env`: the (unwrapped) env to run in (default: `evaluation_env(trainer)`).

  Returned keys: start_pose [E, 3], success, return, steps, path_length [E],
  code_sq_error [E] (mean squared error of the code the policy read, 0 without
  an encoder), trajectory [T + 1, n, 3] poses of the first n episodes, alive [T + 1, n]; in an env that draws a
  layout per episode also shortest_path and normalizer_l1 [E] (its `references`), layout_id [E] and layouts (the
  first n episodes' `Layout`).
  """
  env = evaluation_env(trainer) if env is None else env
  horizon = env.config.max_steps
  n = min(num_trajectories, episodes)

  @jax.jit
  def run(params, normalizer, key, encoder_params=None):
    k_reset, k_act = jax.random.split(key)
    s = jax.vmap(env.reset)(jax.random.split(k_reset, episodes))
    per_layout = {}
    if hasattr(env, "references"):  # shortest paths on each episode's own layout, 64 layouts at a time
      per_layout = jax.lax.map(env.references, s, batch_size=64)
      # The figures' layouts whole, tags included (the states carry them only where a sensor reads them).
      per_layout.update(layout_id=s.info["layout_id"], layouts=jax.vmap(env.drawn_layout)(s.info["layout_id"][:n]))
    zeros = jnp.zeros(episodes)
    carry = None if reader is None else reader.fresh_carry(s.obs)
    pcarry = trainer.initial_policy_carry(episodes)

    def body(c, k):
      s, alive, ret, success, steps, path, sq_err, carry, pcarry = c
      obs = s.obs
      if reader is not None:
        carry, pred, _, _ = reader.step(encoder_params, carry, s)
        sq_err = sq_err + alive * jnp.mean((pred - obs[..., :reader.code_size]) ** 2, axis=-1)
        obs = reader.mix(obs, pred, 1.0)
      start = (s.info["steps"] == 0).astype(jnp.float32)
      pcarry, a = trainer.act(params, normalizer, pcarry, obs, start, k, deterministic)
      s = jax.vmap(env.step)(s, a)
      ret = ret + alive * s.reward
      ended = (alive > 0) & (s.done > 0)
      success = jnp.where(ended, s.metrics["success"], success)
      steps = jnp.where(ended, s.info["steps"], steps)
      path = jnp.where(ended, s.info["path_length"], path)
      alive = alive * (1.0 - ended)
      return (s, alive, ret, success, steps, path, sq_err, carry, pcarry), (s.info["pose"][:n], alive[:n])

    init = (s, jnp.ones(episodes), zeros, zeros, zeros, zeros, zeros, carry, pcarry)
    (_, _, ret, success, steps, path, sq_err, _, _), (poses, alive) = jax.lax.scan(
        body, init, jax.random.split(k_act, horizon))
    start = s.info["pose"]
    return {
        "code_sq_error": sq_err / jnp.maximum(steps, 1.0),
        "start_pose": start,
        "success": success,
        "return": ret,
        "steps": steps,
        "path_length": path,
        "trajectory": jnp.concatenate([start[None, :n], poses]),
        "alive": jnp.concatenate([jnp.ones((1, n)), alive]),
        **per_layout,
    }

  return run


def _mean_ci(x: np.ndarray) -> dict:
  x = np.asarray(x, dtype=np.float64)
  if x.size == 0:
    return {"mean": None, "ci95": [None, None], "n": 0}
  m = float(x.mean())
  h = 1.96 * float(x.std(ddof=1)) / math.sqrt(x.size) if x.size > 1 else 0.0
  return {"mean": m, "ci95": [m - h, m + h], "n": int(x.size)}


def _wilson(k: int, n: int) -> list[float]:
  if n == 0:
    return [0.0, 1.0]
  z, p = 1.96, k / n
  centre = (p + z * z / (2 * n)) / (1 + z * z / n)
  half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
  # The bounds lie in [0, 1]; at k = 0 or k = n one of them is 0 or 1 exactly, which rounding can miss by an ulp
  # (0 of 5 gave -1e-17: "[-0.0%, 43.4%]" in the printed results).
  return [max(0.0, centre - half), min(1.0, centre + half)]


def normalized_steps(scene: Scene, start_xy: np.ndarray, steps: np.ndarray) -> np.ndarray:
  """The paper's distance-normalized steps: steps / sum over doors of |p0 - D|_1 (no doors: to the goal)."""
  refs = scene.door_centres if len(scene.door_centres) else scene.goal_xy[None]
  d_total = np.abs(start_xy[:, None, :] - refs[None]).sum(axis=(1, 2))
  return steps / d_total


def _references(scene: Scene | None, ep: dict) -> tuple[np.ndarray, np.ndarray]:
  """(shortest path length, normalized steps) per episode: from the env's own per-layout references where the
  runner measured them (procedural layouts), otherwise from the fixed scene."""
  if "shortest_path" in ep:
    return ep["shortest_path"].astype(np.float64), ep["steps"] / ep["normalizer_l1"]
  start = ep["start_pose"][:, :2]
  return shortest_path_length(scene, start), normalized_steps(scene, start, ep["steps"])


def _layout_summary(ids: np.ndarray) -> dict:
  """Which layout stream the episodes' layouts came from and how many distinct ones there were."""
  from eden_jax.scenes.procedural import LAYOUT_STREAMS

  streams = [LAYOUT_STREAMS[p] for p in np.unique(np.asarray(ids) & 1)]  # an id's stream is its lowest bit
  return {"stream": streams[0] if len(streams) == 1 else streams, "distinct": int(np.unique(ids).size)}


def spl(success: np.ndarray, shortest: np.ndarray, travelled: np.ndarray) -> np.ndarray:
  """Success weighted by path length: success * l / max(p, l), per episode."""
  return success * shortest / np.maximum(np.maximum(travelled, shortest), 1e-9)


def success_by_shortest_path(success: np.ndarray, shortest: np.ndarray,
                             edges: tuple[float, ...] = SHORTEST_PATH_BANDS_M) -> list[dict]:
  """Success rate of the episodes whose start's shortest path lies in [edges[i], edges[i + 1]) (the last band
  open: "hi" None), each with its episode count and Wilson interval ("success_rate" None for an empty band).
  Starts with no path (an infinite length) fall in no band."""
  success = np.asarray(success) > 0
  shortest = np.asarray(shortest, dtype=np.float64)
  bands = []
  for i, lo in enumerate(edges):
    hi = edges[i + 1] if i + 1 < len(edges) else None
    inside = np.isfinite(shortest) & (shortest >= lo) & (shortest < (np.inf if hi is None else hi))
    n, k = int(inside.sum()), int(success[inside].sum())
    bands.append({"shortest_path_m": [lo, hi], "episodes": n, "success_rate": k / n if n else None,
                  "success_rate_ci95": _wilson(k, n)})
  return bands


def summarize(scene: Scene | None, ep: dict) -> dict:
  """The eval.json metrics of one seed from the per-episode arrays (`scene` None for per-episode layouts, whose
  references the runner measured)."""
  ep = {k: np.asarray(v) for k, v in ep.items() if k != "layouts"}
  success = ep["success"] > 0
  shortest, ns = _references(scene, ep)
  n, k = success.size, int(success.sum())
  layouts = {"layouts": _layout_summary(ep["layout_id"])} if "layout_id" in ep else {}
  return {
      **layouts,
      "episodes": n,
      "success_rate": k / n,
      "success_rate_ci95": _wilson(k, n),
      "mean_reward": _mean_ci(ep["return"]),
      "mean_steps": _mean_ci(ep["steps"]),
      "mean_steps_success": _mean_ci(ep["steps"][success]),
      "normalized_steps": _mean_ci(ns[success]),
      "spl": _mean_ci(spl(success, shortest, ep["path_length"])),
      "mean_shortest_path_m": float(np.mean(shortest[np.isfinite(shortest)])),
      "success_by_shortest_path": success_by_shortest_path(success, shortest),
      "code_mse": float(np.mean(ep["code_sq_error"])) if "code_sq_error" in ep else 0.0,
  }


def evaluate_seeds(trainer, state, key, episodes: int, deterministic: bool = True, reader=None,
                   encoder_params=None):
  """(per-seed summaries, per-seed raw episode arrays) for a stacked TrainState.

  An online-encoder run is evaluated with its own encoder (the policy reads the
  prediction only); `reader` + `encoder_params` put a given encoder in front of
  every seed's policy instead (drop-in evaluation).
  """
  if reader is None and trainer.online is not None:
    reader = trainer.online
  runner = make_episode_runner(trainer, episodes, deterministic=deterministic, reader=reader)  # in evaluation_env
  num_seeds = jax.tree.leaves(state.params)[0].shape[0]
  summaries, raws = [], []
  for s in range(num_seeds):
    params = jax.tree.map(lambda x: x[s], state.params)
    normalizer = jax.tree.map(lambda x: x[s], state.normalizer)
    enc = encoder_params
    if enc is None and reader is not None:
      enc = jax.tree.map(lambda x: x[s], state.encoder.params)
    raw = jax.device_get(runner(params, normalizer, jax.random.fold_in(key, s), enc))
    raws.append(raw)
    summaries.append(summarize(getattr(trainer.env.unwrapped, "scene", None), raw))
  return summaries, raws


def readings(cfg) -> dict:
  """The run's reading of each of the paper's ambiguous definitions that applies to it (position encoding,
  office control period), for its records."""
  out = {}
  if cfg.env.modality == "position":
    out["position_encoding"] = cfg.env.position_encoding
  if cfg.env.procedural:  # evaluation_env: zero-shot, on the layout stream training never draws from
    out["layouts"] = "held_out goals" if cfg.layout.scene else "held_out"
    if cfg.layout.scene:
      out["layout_scene"] = cfg.layout.scene
    if cfg.env.physics:
      out.update(tier="physics", control_period_s=cfg.env.control_period_s, physics_timestep_s=cfg.env.physics_timestep)
  elif load_scene(cfg.env.scene).tier == "gazebo":
    out["control_period_s"] = cfg.env.control_period_s
    if cfg.env.physics:
      out["physics_timestep_s"] = cfg.env.physics_timestep
  return out


def eval_record(cfg, summaries: list[dict], step: int, deterministic: bool, encoder: str | None = None) -> dict:
  """The record eval.json holds: what was evaluated (scene, modality, the code the policy read, the readings),
  after how many env steps, on which card, and each seed's summary.

  `encoder` says which code the policy read (default: the run's own, see `evaluate_seeds`).
  """
  rates = [s["success_rate"] for s in summaries]
  return {
      "scene": cfg.env.scene,
      "modality": cfg.env.modality,
      "code_read_by_policy": encoder or ("online encoder" if cfg.online_encoder is not None else "ground truth"),
      "lidar": cfg.env.lidar,
      **readings(cfg),
      "env_steps_per_seed": step,
      "deterministic": deterministic,
      "device": jax.devices()[0].device_kind,
      "seeds": [cfg.ppo.seed + i for i in range(len(summaries))],
      "success_rate_mean_over_seeds": float(np.mean(rates)),
      "success_rate_min_over_seeds": float(np.min(rates)),
      "per_seed": summaries,
  }


def save_eval(run_dir: Path, cfg, record: dict, raws: list[dict], name: str = "eval") -> None:
  """Writes `record` as <name>.json into `run_dir`, and <name>_trajectories.png: the first seed's sample
  trajectories over the floorplan."""
  run_dir = Path(run_dir)
  run_dir.mkdir(parents=True, exist_ok=True)
  write_atomic(run_dir / f"{name}.json", json.dumps(record, indent=1) + "\n")
  raw = raws[0]
  paths, oks = [], []
  for j in range(raw["trajectory"].shape[1]):
    alive = raw["alive"][:, j] > 0
    last = int(alive.sum()) + 1  # poses while alive plus the final one
    paths.append(raw["trajectory"][:last, j, :2])
    oks.append(bool(raw["success"][j] > 0))
  title = (f"{cfg.env.scene}, {cfg.env.modality}: seed {cfg.ppo.seed}, {record['env_steps_per_seed']:,} steps, "
           f"success {record['per_seed'][0]['success_rate']:.1%}")
  if "layouts" in raw:  # one panel per episode, each on its own layout
    layouts = [jax.tree.map(lambda x, j=j: np.asarray(x[j]), raw["layouts"]) for j in range(len(paths))]
    from eden_jax.envs.procedural_env import ProceduralConfig

    plot_layout_trajectories(layouts, paths, oks, ProceduralConfig.success_radius,
                             run_dir / f"{name}_trajectories.png", title=title)
    return
  plot_trajectories(load_scene(cfg.env.scene), paths, oks, run_dir / f"{name}_trajectories.png", title=title)


def write_eval(run_dir: Path, cfg, summaries: list[dict], raws: list[dict], step: int, deterministic: bool,
               name: str = "eval", encoder: str | None = None) -> dict:
  """`eval_record` written by `save_eval` into `run_dir`; returns the record."""
  record = eval_record(cfg, summaries, step, deterministic, encoder)
  save_eval(run_dir, cfg, record, raws, name)
  return record


def format_summary(record: dict) -> str:
  policy = "deterministic" if record["deterministic"] else "stochastic"
  code = f", reading the {record.get('code_read_by_policy', 'ground truth')} code" if record["modality"] == "grid" \
      else ""
  lines = [f"evaluation: {record['scene']} / {record['modality']} after {record['env_steps_per_seed']:,} env steps "
           f"per seed ({policy} policy{code})"]
  for seed, s in zip(record["seeds"], record["per_seed"]):
    lo, hi = s["success_rate_ci95"]
    ns = s["normalized_steps"]["mean"]
    lines.append(
        f"  seed {seed}: success {s['success_rate']:.1%} [{lo:.1%}, {hi:.1%}] of {s['episodes']}, "
        f"reward {s['mean_reward']['mean']:+.3f}, steps {s['mean_steps']['mean']:.1f}, "
        f"normalized steps {'n/a' if ns is None else f'{ns:.2f}'}, SPL {s['spl']['mean']:.3f}")
    if "success_by_shortest_path" in s:
      lines.append("    by shortest path: " + ", ".join(_band_text(b) for b in s["success_by_shortest_path"]
                                                        if b["episodes"]))
  return "\n".join(lines)


def _band_text(band: dict) -> str:
  lo, hi = band["shortest_path_m"]
  where = f"{lo:g}-{hi:g} m" if hi is not None else f">= {lo:g} m"
  return f"{where} {band['success_rate']:.0%} of {band['episodes']}"
