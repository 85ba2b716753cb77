"""A trained run for a robot: ``python -m eden_jax.export RUN_DIR [--out DIR] [--run-seed N]``.

Writes into DIR (default RUN_DIR/export) ONNX models made by jax2onnx from the run's own JAX functions (no
hand-written graph), for one env (batch 1), and what a controller needs to drive them:

* ``policy.onnx``: the observation (``observation`` [1, V]; for the image policy ``image`` uint8 [1, S, S, 3] and
  ``vector`` [1, V]) -> ``action`` [1, 2], the deterministic action (the tanh-Gaussian's mode) in [-1, 1], the
  run's observation normalizer inside the graph. The recurrent policy also takes an episode-start flag ``start``
  [1] and its LSTM carries (``carry_0`` ... in, ``carry_out_0`` ... out: the actor's and the critic's c and h).
* ``pose_features.onnx``, where the observation has parts read off the pose: ``pose`` [3] (x, y in metres in the
  scene's frame, heading in radians) -> those parts (grid code and head direction, or the position encoding), with
  the run's own grid cells or the scene's bounds: every step for a ground-truth policy, at the start pose only
  (the encoder's initial carry) for an online-encoder run.
* ``encoder_step.onnx`` and ``encoder_reset.onnx``, for a run with the online grid encoder: (``inputs`` [1, I]
  the landmark features and the velocity, ``c``, ``h`` [1, L]) -> (``code`` [1, C] the predicted grid code and
  head direction, ``c_out``, ``h_out``), and ``code`` [1, C] (the start pose's) -> the paper's initial carry.
* ``model_card.json``: the observation's parts in order with sizes and units, the action and the motion scheme's
  constants (beta, v_max, w_max, the control period), the files, the run (config, env steps, card, test success).

`eden_jax.deploy.Controller` runs them with numpy and onnxruntime alone. A run that cannot be exported (no
checkpoint, an op jax2onnx cannot convert, procedural layouts) is an `ExportError` (exit code 2 on the CLI).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

CARD = "model_card.json"
UNITS = {"grid": "grid-cell code in [-1, 1] (the run's cells at the pose)", "head_direction": "[sin, cos] of the heading",
         "position": "position encoding over the scene's bounds (the run's position-encoding)",
         "velocity": "odometry (v, w) divided by (v_max, w_max): the controller divides m/s and rad/s",
         "detector": "goal detector (sin(pi u / 2), cos(pi u / 2)) of the goal's image x u, zeros when unseen",
         "landmarks": "tag features: one-hot id of the tag nearest the image centre, sin and cos of pi c / 2 of its "
                      "corners' image coordinates c (TL, TR, BR, BL; zeros when none is seen)",
         "lidar": "ranges divided by the LiDAR's range, clipped at 1 (beam 0 ahead, counter-clockwise)",
         "image": "uint8 RGB camera image, row 0 at the top"}


class ExportError(RuntimeError):
  """A run that cannot be exported; the message says why."""


def _motion(cfg, inner) -> dict:
  """The motion scheme's constants: normalized velocity v <- clip(v + beta a, -1, 1); the command is
  (v_max v, w_max w) in m/s and rad/s."""
  c = inner.config
  robot = getattr(inner, "robot", None)
  if robot is not None:  # the physics tier: the Twist in m/s and rad/s, held for the control period
    period, v_max, w_max = robot.control_dt, robot.v_max, robot.w_max
  elif cfg.env.control_period or inner.scene.tier == "gazebo":  # the office scenes' kinematic tier
    period = cfg.env.control_period_s
    v_max, w_max = c.v_max / period, c.w_max / period
  else:  # MiniWorld steps: the paper's reading of a step as about one simulated second
    period, v_max, w_max = 1.0, c.v_max, c.w_max
  return {"beta": [c.beta_v, c.beta_w], "v_max_m_per_s": v_max, "w_max_rad_per_s": w_max, "control_period_s": period}


def _save(fn, inputs, names, outputs, path: Path) -> str:
  from jax2onnx import to_onnx

  try:
    to_onnx(fn, inputs, model_name=path.stem, input_names=names, output_names=outputs, return_mode="file",
            output_path=str(path))
  except Exception as e:  # noqa: BLE001 (jax2onnx raises many kinds for an op it has no plugin for)
    raise ExportError(f"jax2onnx could not convert {path.stem} ({type(e).__name__}: {e})") from None
  return path.name


def export_run(run_dir: str | Path, out: str | Path | None = None, seed_index: int = 0) -> Path:
  """Writes the run's ONNX models and model card into `out` (default RUN_DIR/export); returns `out`."""
  from eden_jax.runs import RunError, load_run

  run_dir = Path(run_dir)
  out = Path(out) if out is not None else run_dir / "export"
  try:
    run = load_run(run_dir)
    params, normalizer = run.seed_params(seed_index)
  except RunError as e:
    raise ExportError(str(e)) from None
  cfg, tr = run.cfg, run.trainer
  inner = tr.env.unwrapped
  if cfg.env.procedural:
    raise ExportError(f"{run_dir} trained on procedural layouts: their goal-conditioned observation is not exported "
                      f"yet (the fixed scenes' runs are)")
  out.mkdir(parents=True, exist_ok=True)
  f32 = lambda *shape: jax.ShapeDtypeStruct(shape, jnp.float32)
  key = jax.random.PRNGKey(0)
  files = {}
  size = inner.observation_size
  vec = size["vector"] if tr.images else size
  if tr.images:
    side = size["image"]

    def policy(image, vector):
      return tr.policy(params, normalizer, {"image": image, "vector": vector}, key, deterministic=True)

    files["policy"] = _save(policy, [jax.ShapeDtypeStruct((1, *side), jnp.uint8), f32(1, vec)],
                            ["image", "vector"], ["action"], out / "policy.onnx")
  elif tr.recurrent:  # the LSTM carries (actor's and critic's (c, h)) in and out, flattened: carry_0, ...
    leaves, tree = jax.tree.flatten(tr.initial_policy_carry(1))
    n = len(leaves)

    from eden_jax.networks.recurrent import RecurrentActorCritic

    def policy(observation, start, *carry):  # Trainer.act's numbers, one step without flax's scan (one_step)
      carry, logits, _ = tr.net.apply(params, jax.tree.unflatten(tree, carry), tr.normalize(normalizer, observation),
                                      start, method=RecurrentActorCritic.one_step)
      return (tr.dist.mode(logits), *jax.tree.leaves(carry))

    files["policy"] = _save(policy, [f32(1, vec), f32(1), *[f32(*x.shape) for x in leaves]],
                            ["observation", "start", *[f"carry_{i}" for i in range(n)]],
                            ["action", *[f"carry_out_{i}" for i in range(n)]], out / "policy.onnx")
  else:
    files["policy"] = _save(lambda observation: tr.policy(params, normalizer, observation, key, deterministic=True),
                            [f32(1, vec)], ["observation"], ["action"], out / "policy.onnx")
  parts = list(inner.vector_sensors) if hasattr(inner, "vector_sensors") else list(inner.obs_sensors)
  pose_parts = [p for p in ("grid", "head_direction", "position") if p in parts]
  if tr.online is not None:  # the encoder gives the grid code and head direction from landmarks and velocity
    enc = jax.tree.map(lambda x: x[seed_index], run.state.encoder.params)
    reader = tr.online  # an EncoderReader: the module, its sizes and the paper's initial carry
    n_in, n_code, lstm = reader.input_size, reader.code_size, reader.lstm_size

    def encoder_step(inputs, c, h):
      (c, h), code = reader.module.apply(enc, (c, h), inputs)
      return code, c, h

    files["encoder_step"] = _save(encoder_step, [f32(1, n_in), f32(1, lstm), f32(1, lstm)], ["inputs", "c", "h"],
                                  ["code", "c_out", "h_out"], out / "encoder_step.onnx")
    files["encoder_reset"] = _save(lambda code: reader.fresh_carry(code), [f32(1, n_code)], ["code"], ["c", "h"],
                                   out / "encoder_reset.onnx")
    encoder = {"inputs": list(reader.input_sensors), "input_size": n_in, "code_size": n_code, "lstm_size": lstm,
               "final_mix_weight": float(reader.weight(cfg.ppo.total_iterations))}
  else:
    encoder = None
  if pose_parts:
    sens = inner.sensors

    def pose_features(pose):
      return jnp.concatenate([getattr(sens, p)(pose) for p in pose_parts])

    files["pose_features"] = _save(pose_features, [f32(3)], ["pose"], ["features"], out / "pose_features.onnx")
  ev = run_dir / "eval.json"
  test = json.loads(ev.read_text()) if ev.exists() else None
  card = {
      "run": str(run_dir), "run_seed": seed_index, "env_steps_per_seed": run.step,
      "scene": cfg.env.scene, "modality": cfg.env.modality, "policy": cfg.network.policy,
      "tier": "physics" if cfg.env.physics else "kinematic",
      "observation": [{"name": p, "size": int(inner.sensors.size(p)) if p != "image" else None,
                       "units": UNITS.get(p, "")} for p in inner.obs_sensors],
      "pose_parts": pose_parts, "encoder": encoder,
      "image_shape": list(size["image"]) if tr.images else None,
      "lidar_range_m": float(inner.sensors.cfg.lidar_range) if "lidar" in parts else None,
      "policy_carry_shapes": ([list(x.shape) for x in jax.tree.leaves(tr.initial_policy_carry(1))] if tr.recurrent
                              else None),
      "action": "accelerations (a_v, a_w) in [-1, 1]: the deterministic policy's",
      "motion": _motion(cfg, inner),
      "files": files,
      "device": test and test.get("device"),
      "test_success_rate": test and test.get("success_rate_mean_over_seeds"),
      "config": cfg.flat() if hasattr(cfg, "flat") else None,
  }
  (out / CARD).write_text(json.dumps(card, indent=1, default=str) + "\n")
  return out


def check_parity(run_dir: str | Path, export_dir: str | Path, steps: int = 1000, seed_index: int = 0,
                 key: int = 3) -> dict:
  """Drives the run's env `steps` steps with its deterministic JAX policy (the online encoder's prediction as the
  code, as on a robot) and feeds the `eden_jax.deploy.Controller` of `export_dir` the same readings in its units
  (velocity in m/s and rad/s, LiDAR in m, the pose, the tag features, the image): the largest difference between
  the two actions, written into the model card as `parity` and returned."""
  from eden_jax.deploy import Controller
  from eden_jax.runs import load_run

  run = load_run(run_dir)
  tr, env = run.trainer, run.env
  params, normalizer = run.seed_params(seed_index)
  ctl = Controller(export_dir)
  online = tr.online
  enc = None if online is None else jax.tree.map(lambda x: x[seed_index], run.state.encoder.params)
  one = lambda t: jax.tree.map(lambda x: x[None], t)
  k = jax.random.PRNGKey(0)
  encode = jax.jit(lambda c, s: online.step(enc, c, s)) if online is not None else None
  policy = jax.jit(lambda o: tr.policy(params, normalizer, o, k, deterministic=True)[0])
  recurrent = jax.jit(lambda c, o, s: tr.act(params, normalizer, c, o, s, k, True))
  step, state = jax.jit(env.step), jax.jit(env.reset)(jax.random.PRNGKey(key))
  readings = _readings(ctl, tr)
  worst, carry, pcarry = 0.0, None, None
  for _ in range(steps):
    first = int(state.info["steps"]) == 0
    obs = one(state.obs)
    if first:
      ctl.reset(start_pose=np.asarray(state.info["pose"]))
      carry = None if online is None else online.fresh_carry(obs)
      pcarry = tr.initial_policy_carry(1)
    sensors = readings(state)
    if online is not None:
      carry, pred, _, _ = encode(carry, one(state))
      obs = online.mix(obs, pred, 1.0)
    if tr.recurrent:
      pcarry, a = recurrent(pcarry, obs, jnp.asarray([float(first)]))
      a = a[0]
    else:
      a = policy(obs)
    worst = max(worst, float(np.abs(ctl.action(sensors) - np.asarray(a)).max()))
    state = step(state, a)
  record = {"steps": steps, "max_abs_action_difference": worst, "env_key": key}
  _update_card(export_dir, "parity", record)
  return record


def closed_loop(run_dir: str | Path, export_dir: str | Path, episodes: int = 200, seed_index: int = 0,
                key: int = 11) -> dict:
  """`episodes` episodes of the run's env driven by the exported controller (its action each step, from the
  readings in a robot's units: `check_parity`'s), and the same episodes (the same keys) by the deterministic JAX
  policy: each one's success rate with its Wilson 95 % interval, written into the model card as `closed_loop`."""
  from eden_jax.deploy import Controller
  from eden_jax.evaluation import _wilson
  from eden_jax.runs import load_run

  run = load_run(run_dir)
  tr, env = run.trainer, run.env
  if tr.online is not None or tr.recurrent:
    raise ExportError("closed_loop drives memoryless ground-truth policies (the online encoder's and the recurrent "
                      "policy's carries: check_parity compares them step by step)")
  params, normalizer = run.seed_params(seed_index)
  ctl = Controller(export_dir)
  k = jax.random.PRNGKey(0)
  policy = jax.jit(lambda o: tr.policy(params, normalizer, o[None], k, deterministic=True)[0])
  reset, step = jax.jit(env.unwrapped.reset), jax.jit(env.unwrapped.step)
  readings = _readings(ctl, tr)
  wins = {"controller": 0, "jax": 0}
  for ep in range(episodes):
    for who in wins:
      state = reset(jax.random.fold_in(jax.random.PRNGKey(key), ep))
      ctl.reset(start_pose=np.asarray(state.info["pose"]))
      while True:
        a = ctl.action(readings(state)) if who == "controller" else policy(state.obs)
        state = step(state, jnp.asarray(a))
        if float(state.done) > 0:
          wins[who] += int(float(state.metrics["success"]) > 0)
          break
  rec = {"episodes": episodes, "env_key": key,
         **{f"{w}_success_rate": n / episodes for w, n in wins.items()},
         **{f"{w}_success_ci95": _wilson(n, episodes) for w, n in wins.items()}}
  rec["within_interval"] = rec["jax_success_ci95"][0] <= rec["controller_success_rate"] <= rec["jax_success_ci95"][1]
  _update_card(export_dir, "closed_loop", rec)
  return rec


def _readings(ctl, tr):
  """A function from an env state (one env) to the sensors a robot would give the controller: the pose, the
  velocity in m/s and rad/s, LiDAR ranges in m, the goal's image x or None, the image."""
  vector_parts = [p for p in ctl.parts if p != "image"]
  offsets = {p: sum(ctl.sizes[q] for q in vector_parts[:i]) for i, p in enumerate(vector_parts)}

  def readings(state):
    sensors = {"pose": np.asarray(state.info["pose"]),
               "velocity": np.asarray(state.info["measured_velocity"]) * ctl._limits}
    vector = np.asarray(state.obs["vector"] if tr.images else state.obs)
    part = lambda name: vector[offsets[name]:offsets[name] + ctl.sizes[name]]
    if "lidar" in offsets:
      sensors["lidar"] = part("lidar") * ctl.card["lidar_range_m"]
    if "detector" in offsets:  # the reading (sin, cos) of pi u / 2, or zeros: back to u, or None
      sin_cos = part("detector")
      sensors["detector"] = float(np.arctan2(*sin_cos) * 2 / np.pi) if np.any(sin_cos) else None
    if tr.images:
      sensors["image"] = np.asarray(state.obs["image"])
    if tr.online is not None:
      sensors.update({n: np.asarray(state.info["sensors"][n]) for n in tr.online.input_sensors if n != "velocity"})
    return sensors

  return readings


def _update_card(export_dir, key: str, record: dict) -> None:
  card_path = Path(export_dir) / CARD
  card = json.loads(card_path.read_text())
  card[key] = record
  card_path.write_text(json.dumps(card, indent=1, default=str) + "\n")


def main(argv: list[str] | None = None) -> int:
  p = argparse.ArgumentParser(prog="python -m eden_jax.export", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("run_dir", type=Path)
  p.add_argument("--out", type=Path, default=None, help="folder for the models (default: RUN_DIR/export)")
  p.add_argument("--run-seed", type=int, default=0, help="which of the run's --num-seeds policies (0: the first)")
  p.add_argument("--check", type=int, default=1000, metavar="STEPS",
                 help="drive the env this many steps with the JAX policy and the exported controller side by side "
                      "and record their largest action difference in the model card (0: skip)")
  p.add_argument("--closed-loop", type=int, default=0, metavar="EPISODES",
                 help="drive this many episodes with the exported controller and with the JAX policy and record "
                      "both success rates in the model card (memoryless ground-truth policies)")
  args = p.parse_args(argv)
  if args.check < 0 or args.closed_loop < 0:
    print(f"error: --check and --closed-loop must be >= 0, got {args.check}, {args.closed_loop}", file=sys.stderr)
    return 2
  try:
    out = export_run(args.run_dir, args.out, args.run_seed)
    if args.check:
      par = check_parity(args.run_dir, out, args.check, args.run_seed)
      print(f"parity over {par['steps']} steps: largest action difference {par['max_abs_action_difference']:.2e}")
    if args.closed_loop:
      cl = closed_loop(args.run_dir, out, args.closed_loop, args.run_seed)
      lo, hi = cl["jax_success_ci95"]
      print(f"closed loop over {cl['episodes']} episodes: controller {cl['controller_success_rate']:.1%}, JAX policy "
            f"{cl['jax_success_rate']:.1%} [{lo:.1%}, {hi:.1%}]")
  except ExportError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  card = json.loads((out / CARD).read_text())
  sizes = ", ".join(f"{f} {(out / f).stat().st_size / 1024:.0f} KiB" for f in card["files"].values())
  print(f"wrote {out}: {sizes}, {CARD}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
