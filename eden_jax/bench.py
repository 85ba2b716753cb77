"""Throughput benchmarks: ``python -m eden_jax.bench env --scene complex_room --num-envs 256``.

Each benchmark times a jitted program after compiling it (compile time is
reported apart), repeats it, and writes one JSON record (device, versions,
settings, steps/s) to ``--out`` (default: experiments/results/).
"""

from __future__ import annotations

import time as _time

_T0 = _time.perf_counter()  # the process's start, near enough: before JAX is imported (bench solve's clock)

import argparse  # noqa: E402
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

import eden_jax
from eden_jax.machine import cpu_model
from eden_jax.networks.cnn import KERNEL_GRADS
from eden_jax.ppo.config import PRESETS, SEED_LOOPS
from eden_jax.envs import SENSOR_NAMES, batch_step, make_env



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
      "cpu_model": cpu_model(),
      "versions": {
          "eden_jax": eden_jax.__version__,
          "jax": jax.__version__,
          "mujoco": mujoco.__version__,
          "brax": brax.__version__,
          "flax": flax.__version__,
          "python": sys.version.split()[0],
      },
  }


def device_tag(rec: dict) -> str:
  """The device part of a results file name: cpu-<n>core or the card's name (`rec`: a record's device fields, or a
  line of a run's devices.jsonl)."""
  return f"cpu-{rec.get('cpu_count')}core" if rec["platform"] == "cpu" else rec["device"].replace(" ", "_")


def _write(out: Path | None, default_stem: str, record, quiet: bool = False) -> Path:
  """Writes `record` as JSON to `out` (a file, or a folder to put <default_stem>.json in) or
  experiments/results/<default_stem>.json (whole or not at all: through a temporary file and a rename); returns
  the path."""
  out = out or Path("experiments/results")
  if out.is_dir() or not out.suffix:  # a folder, existing or to make: the record gets its default name in it
    out = out / f"{default_stem}.json"
  out.parent.mkdir(parents=True, exist_ok=True)
  tmp = out.with_name(out.name + ".tmp")
  tmp.write_text(json.dumps(record, indent=1) + "\n")
  tmp.replace(out)
  if not quiet:
    print(f"wrote {out}")
  return out


def bench_env_sensors(sensors: str) -> tuple[str, ...]:
  """The extra sensors `bench env --sensors` computes besides the modality's."""
  if sensors in ("all", "vector"):  # vector: all but the camera's features (what "all" read before "visual")
    skip = ("velocity", "image") + (("visual",) if sensors == "vector" else ())
    return tuple(n for n in SENSOR_NAMES if n not in skip)
  if sensors == "encoder":
    from eden_jax.encoder.online import ENCODER_SENSORS

    return tuple(ENCODER_SENSORS)  # what the online encoder's env adds
  return ()


def bench_env(scene: str, num_envs: int, steps: int, modality: str, sensors: str, lidar: bool,
              repeats: int, seed: int = 0, physics: bool = False) -> dict:
  """Env steps/s of a jitted `lax.scan` of `steps` vmapped steps with random actions.

  `physics`: the high-fidelity tier (the base moved by `mjx.step`, default `RobotConfig`).
  """
  from eden_jax.envs import RobotConfig

  extra = bench_env_sensors(sensors)
  env = make_env(scene, modality=modality, lidar=lidar, extra_sensors=extra,
                 physics=RobotConfig() if physics else None)

  def rollout(state, key):
    def body(carry, k):
      s, ret = carry
      a = jax.random.uniform(k, (num_envs, 2), minval=-1.0, maxval=1.0)
      s = batch_step(env)(s, a)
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
      "tier": "physics" if physics else "kinematic",
      "scene": scene,
      "modality": modality,
      "lidar": lidar,
      # What the scan computed, named: a label stays true when an option's meaning grows.
      "sensors": f"{sensors} ({', '.join(extra)})" if sensors in ("all", "vector") else
                 f"encoder inputs ({', '.join(extra)})" if sensors == "encoder" else modality,
      "extra_sensors": list(extra),
      "num_envs": num_envs,
      "scan_steps": steps,
      "repeats": repeats,
      "compile_s": round(compile_s, 3),
      "seconds_median": med,
      "steps_per_s_median": num_envs * steps / med,
      "steps_per_s_best": num_envs * steps / best,
      **_device_record(),
  }


def bench_control_period(scene: str, periods: list[float], timesteps: list[float], num_envs: int, steps: int,
                         seed: int = 0) -> dict:
  """The physics tier's cost and stability at each control period x physics timestep: random accelerations
  for `steps` env steps of `num_envs` envs from random starts (episodes auto-reset). Per pair: env steps/s
  (median of 3 timed scans after a warm-up), the fraction of steps whose physics went non-finite, the fraction of
  poses outside the arena (a base pushed through a wall), collisions per step, and how far the base's speed
  falls short of the commanded Twist where it drove freely (no contact; a lagging or unstable actuator)."""
  from eden_jax.envs import RobotConfig

  rows = []
  for period in periods:
    for dt in timesteps:
      if dt > period * (1 + 1e-9):  # no physics step longer than the env step
        continue
      substeps = max(1, round(period / dt))
      robot = RobotConfig(control_dt=period, substeps=substeps)
      env = make_env(scene, lidar=True, physics=robot)
      inner = env.unwrapped
      xmin, ymin, xmax, ymax = inner.scene.arena

      def rollout(state, key):
        def body(s, k):
          a = jax.random.uniform(k, (num_envs, 2), minval=-1.0, maxval=1.0)
          n = jax.vmap(env.step)(s, a)
          pose = n.info["pose"]
          outside = (pose[:, 0] < xmin) | (pose[:, 0] > xmax) | (pose[:, 1] < ymin) | (pose[:, 1] > ymax)
          free = (n.metrics["collision"] == 0) & (n.done == 0)
          lag = jnp.abs(n.info["measured_velocity"][:, 0] - n.info["velocity"][:, 0])
          return n, {"nonfinite": n.metrics["physics_nonfinite"], "outside": outside.astype(jnp.float32),
                     "collision": n.metrics["collision"], "lag": jnp.where(free, lag, 0.0),
                     "free": free.astype(jnp.float32)}
        return jax.lax.scan(body, state, jax.random.split(key, steps))

      key = jax.random.PRNGKey(seed)
      state = jax.jit(jax.vmap(env.reset))(jax.random.split(key, num_envs))
      t0 = time.perf_counter()
      run = jax.jit(rollout, donate_argnums=0).lower(state, key).compile()
      compile_s = time.perf_counter() - t0
      state, stats = run(state, key)
      jax.block_until_ready(stats)
      times, agg = [], {k: 0.0 for k in ("nonfinite", "outside", "collision", "lag", "free")}
      for r in range(3):
        t0 = time.perf_counter()
        state, stats = run(state, jax.random.fold_in(key, r + 1))
        jax.block_until_ready(stats)
        times.append(time.perf_counter() - t0)
        for k in agg:
          agg[k] += float(jnp.sum(stats[k]))
      n = 3 * steps * num_envs
      med = sorted(times)[1]
      rows.append({"control_period_s": period, "physics_timestep_s": period / substeps, "substeps": substeps,
                   "env_steps_per_s": num_envs * steps / med, "compile_s": round(compile_s, 2),
                   "nonfinite_fraction": agg["nonfinite"] / n, "outside_arena_fraction": agg["outside"] / n,
                   "collisions_per_step": agg["collision"] / n,
                   "mean_speed_shortfall_free": agg["lag"] / max(agg["free"], 1.0)})
  return {"bench": "control_period", "scene": scene, "num_envs": num_envs, "scan_steps": steps,
          "actions": "uniform random accelerations in [-1, 1]", "rows": rows, **_device_record()}


def bench_render(scene: str, num_envs: int, frames: int, size: int, repeats: int, seed: int = 0) -> dict:
  """Camera frames/s: a jitted scan of `frames` vmapped renders from random collision-free poses."""
  from eden_jax.envs.camera import Camera, CameraConfig

  env = make_env(scene, auto_reset=False)
  cam = Camera(env.scene, CameraConfig(width=size, height=size))
  poses = jax.vmap(lambda k: env.start_state(k).info["pose"])(jax.random.split(jax.random.PRNGKey(seed), num_envs))

  def run(poses, key):
    def body(acc, k):
      p = poses + jax.random.normal(k, poses.shape) * jnp.array([0.0, 0.0, 0.3])  # turn on the spot
      img = jax.vmap(cam.render)(p)
      return acc + jnp.sum(img[:, ::17, ::17].astype(jnp.int32)), None  # keep every frame live

    return jax.lax.scan(body, jnp.zeros((), jnp.int32), jax.random.split(key, frames))[0]

  fn = jax.jit(run)
  t0 = time.perf_counter()
  compiled = fn.lower(poses, jax.random.PRNGKey(1)).compile()
  compile_s = time.perf_counter() - t0
  jax.block_until_ready(compiled(poses, jax.random.PRNGKey(2)))
  times = []
  for r in range(repeats):
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(poses, jax.random.PRNGKey(3 + r)))
    times.append(time.perf_counter() - t0)
  med = sorted(times)[len(times) // 2]
  return {"bench": "render", "scene": scene, "image": [size, size, 3], "num_envs": num_envs, "scan_frames": frames,
          "repeats": repeats, "compile_s": round(compile_s, 3), "seconds_median": med,
          "frames_per_s": num_envs * frames / med, **_device_record()}


def network_flops_per_env_step(cfg, obs_size: int, action_size: int = 2) -> dict:
  """Multiply-adds of the actor-critic, counted layer by layer, per env step of training.

  Per env step: one forward pass in the rollout, two for the values (obs and
  terminal obs; one for images, whose rollout pass gives the value), and per
  epoch one forward and backward pass (backward = 2 forwards); a FLOP is 2
  multiply-adds.
  """
  if cfg.env.modality == "image":
    from eden_jax.networks.cnn import CONVS, PROJECTION

    side, ch, macs = cfg.env.image_size, 3, 0
    for feat, k, s in CONVS:
      side = (side - k) // s + 1
      macs += side * side * feat * k * k * ch
      ch = feat
    macs += side * side * ch * PROJECTION + (PROJECTION + obs_size) * (2 * action_size + 1)
  else:
    widths = [obs_size, *cfg.network.hidden]
    macs = sum(a * b for a, b in zip(widths, widths[1:])) + widths[-1] * (2 * action_size + 1)
  forward = 2 * macs
  # Vectors: rollout, values, terminal values; images reuse the rollout's value (eden_jax.ppo.training).
  per_step = forward * ((2 if cfg.env.modality == "image" else 3) + 3 * cfg.ppo.epochs)
  return {"forward_flops_per_sample": forward, "network_flops_per_env_step": per_step}


def measure_matmul_tflops(n: int = 8192, precision: str = "highest") -> float:
  """The float32 [n, n] matrix-product rate of this device at `precision` (TFLOP/s), median of 5 after warm-up."""
  a = jax.random.normal(jax.random.PRNGKey(0), (n, n), jnp.float32)
  b = jax.random.normal(jax.random.PRNGKey(1), (n, n), jnp.float32)
  f = jax.jit(lambda x, y: jnp.dot(x, y, precision=precision))
  f(a, b).block_until_ready()
  ts = []
  for _ in range(5):
    t0 = time.perf_counter()
    f(a, b).block_until_ready()
    ts.append(time.perf_counter() - t0)
  return 2 * n**3 / sorted(ts)[2] / 1e12


def train_config(preset_name: str, scene: str, modality: str, num_seeds: int, iterations: int, overrides: dict):
  """The config `bench train` and tools/profile_train.py time: the preset sized for this machine (`eden_jax.preset`:
  the fast preset's GPU size is 4,096 envs x 32 steps, its CPU size 64 x 64; a profile once timed the CPU's size on
  a GPU), `iterations` a call."""
  return eden_jax.preset(preset_name, scene=scene, modality=modality, num_seeds=num_seeds,
                         iterations_per_call=iterations, **overrides)


def solve_config(scene: str, modality: str, seed: int, overrides: dict):
  """The config `bench solve` trains: one seed of the fast preset sized for this machine, as `train_config` (the
  solve once took the CPU's 64 envs x 64 steps on a GPU too)."""
  return eden_jax.preset("fast", scene=scene, modality=modality, seed=seed, **overrides)


def bench_train(preset_name: str, scene: str, modality: str, num_seeds: int, iterations: int, repeats: int,
                overrides: dict) -> dict:
  """Env steps per wall-second of the whole training loop (rollout + GAE + PPO epochs), compile apart."""
  from eden_jax.ppo.build import build_trainer

  cfg = train_config(preset_name, scene, modality, num_seeds, iterations, overrides)
  trainer = build_trainer(cfg)
  state = trainer.distribute(trainer.init_seeds(range(num_seeds)), cfg.run.devices, cfg.run.shard)
  compile_s = trainer.compile(state, iterations)
  state, m = trainer.run(state, iterations)  # warm-up
  jax.block_until_ready(m)
  times = []
  for _ in range(repeats):
    t0 = time.perf_counter()
    state, m = trainer.run(state, iterations)
    jax.block_until_ready(m)
    times.append(time.perf_counter() - t0)
  med = sorted(times)[len(times) // 2]
  rollout_s = _rollout_seconds(trainer, state, iterations, repeats)
  steps = iterations * cfg.ppo.batch_size * num_seeds
  sps = steps / med
  size = trainer.env.observation_size
  net = network_flops_per_env_step(cfg, size["vector"] if isinstance(size, dict) else size)
  rec = {
      "bench": "train",
      "preset": preset_name,
      "scene": scene,
      "modality": modality,
      "num_seeds": num_seeds,
      "config": cfg.flat(),  # flat names, as the flags
      "iterations_per_call": iterations,
      "env_steps_per_call": steps,
      "compile_s": round(compile_s, 3),
      "seconds_median": med,
      "env_steps_per_s": sps,
      "rollout_seconds_median": rollout_s,
      "rollout_fraction": rollout_s / med,
      **net,
      "network_tflops_achieved": net["network_flops_per_env_step"] * sps / 1e12,
      **_device_record(),
  }
  rec.update(network_rate_fractions(rec["network_tflops_achieved"], n=8192 if platform == "gpu" else 2048))
  return rec


def network_rate_fractions(achieved_tflops: float, n: int) -> dict:
  """The networks' achieved rate as a fraction of this device's matrix-product rate, measured now at both
  precisions. The headline, `network_fraction_of_default_precision_rate`, is against the default precision,
  the one the networks run at (TF32 on an H100's tensor cores); the fp32 (`highest`) fraction is beside it."""
  default = measure_matmul_tflops(n, precision="default")
  fp32 = measure_matmul_tflops(n, precision="highest")
  return {"measured_default_precision_matmul_tflops": default, "measured_fp32_matmul_tflops": fp32,
          "matmul_size": n, "network_fraction_of_default_precision_rate": achieved_tflops / default,
          "network_fraction_of_fp32_rate": achieved_tflops / fp32}


def bench_recurrent(scene: str, unrolls: list[int], num_seeds: int, iterations: int, repeats: int,
                    overrides: dict) -> dict:
  """The recurrent policy's training loop at the paper's office setting (`--preset paper`: 6 envs, rollout 512,
  10 epochs of whole sequences) for each unroll of its LSTM scan (`networks.recurrent.SCAN_UNROLL`), one
  `bench_train` each, in this process."""
  from eden_jax.networks import recurrent

  platform = "cpu" if jax.default_backend() == "cpu" else "gpu"
  default = recurrent.SCAN_UNROLL.get(platform, 1)
  rows = []
  try:
    for u in unrolls:
      recurrent.SCAN_UNROLL[platform] = u
      r = bench_train("paper", scene, "grid", num_seeds, iterations, repeats, overrides)
      rows.append({"unroll": u, "compile_s": r["compile_s"], "seconds_median": r["seconds_median"],
                   "env_steps_per_s": r["env_steps_per_s"], "env_steps_per_s_per_seed": r["env_steps_per_s"] / num_seeds,
                   "rollout_fraction": r["rollout_fraction"]})
  finally:
    recurrent.SCAN_UNROLL[platform] = default
  return {"bench": "recurrent", "scene": scene, "num_seeds": num_seeds, "iterations_per_call": iterations,
          "overrides": overrides, "config": r["config"], "default_unroll": default, "unrolls": rows,
          **_device_record()}


def _rollout_seconds(trainer, state, iterations: int, repeats: int) -> float:
  """Median seconds of `iterations` rollouts alone (env steps, sensors, policy forward; no GAE, no update):
  what the rollout costs of a timed call. The state is not advanced (the same rollout each time)."""
  w = jnp.zeros(())
  roll = jax.jit(jax.vmap(lambda ts: trainer._rollout(ts, ts.rng, w)[3]["reward"].sum()))
  jax.block_until_ready(roll(state))
  times = []
  for _ in range(repeats):
    t0 = time.perf_counter()
    out = [roll(state) for _ in range(iterations)]
    jax.block_until_ready(out)
    times.append(time.perf_counter() - t0)
  return sorted(times)[len(times) // 2]


def bench_scale(preset_name: str, scene: str, modality: str, device_counts: list[int], iterations: int,
                repeats: int, layout: str, scaling: str, overrides: dict) -> dict:
  """Training env steps/s against the number of devices (`bench_train` on meshes of each size).

  weak scaling: each device keeps the one-device batch (num_envs and minibatch-size grow with the count;
  with layout seeds, the seed count does); strong: the global batch stays. Efficiency = steps/s on n devices
  / (n x steps/s on one)."""
  from eden_jax.ppo.config import preset

  platform = "cpu" if jax.default_backend() == "cpu" else "gpu"
  base = preset(preset_name, platform, scene=scene, modality=modality, **overrides)
  rows = []
  for n in device_counts:
    over = {**overrides, "devices": n, "shard": layout}
    seeds = 1
    if scaling == "weak" and layout == "envs":
      over.update(num_envs=base.ppo.num_envs * n, minibatch_size=base.ppo.minibatch_size * n)
    elif scaling == "weak":
      seeds = n
    elif layout == "seeds":
      seeds = max(device_counts)
    rec = bench_train(preset_name, scene, modality, seeds, iterations, repeats, over)
    rows.append({"devices": n, "num_envs": rec["config"]["num_envs"], "num_seeds": seeds,
                 "env_steps_per_s": rec["env_steps_per_s"], "compile_s": rec["compile_s"], "train": rec})
    print(f"{rec['device']}: {n} device(s), {rec['config']['num_envs']} envs x {seeds} seed(s): "
          f"{rec['env_steps_per_s']:,.0f} env steps/s", flush=True)
  one = next((r for r in rows if r["devices"] == 1), None)
  for r in rows:
    r["scaling_efficiency"] = None if one is None else r["env_steps_per_s"] / (r["devices"] * one["env_steps_per_s"])
  return {"bench": "scale", "preset": preset_name, "scene": scene, "modality": modality, "layout": layout,
          "scaling": scaling, "rows": rows, **_device_record()}


def bench_cache(train_args: list[str], processes: int) -> dict:
  """Wall time of the same `python -m eden_jax.train` run in `processes` fresh processes, each with its own
  PYTHONHASHSEED, sharing one persistent compilation cache that starts empty: the first compiles, the later ones
  should load every program (as a warm GPU machine's next call does with tools/gpu/gpu_common.sh's cache)."""
  import os
  import subprocess
  import tempfile

  rows = []
  with tempfile.TemporaryDirectory(prefix="eden_jax_bench_cache_") as tmp:
    cache = Path(tmp) / "xla_cache"
    for i in range(processes):
      run = Path(tmp) / f"run{i}"
      env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(cache), "PYTHONHASHSEED": str(i + 1)}
      t0 = time.perf_counter()
      done = subprocess.run([sys.executable, "-m", "eden_jax.train", *train_args, "--run-dir", str(run)], env=env,
                            capture_output=True, text=True)
      wall = time.perf_counter() - t0
      if done.returncode != 0:
        raise RuntimeError(f"python -m eden_jax.train {' '.join(train_args)} exited {done.returncode}:\n"
                           f"{done.stderr[-2000:]}")
      ev = json.loads((run / "eval.json").read_text())
      rows.append({"process": i, "python_hash_seed": i + 1, "wall_s": wall,
                   "cache_entries_after": sum(1 for _ in cache.iterdir()),
                   "success_rate": ev["success_rate_mean_over_seeds"]})
  later = min(r["wall_s"] for r in rows[1:]) if len(rows) > 1 else None
  return {"bench": "compilation_cache", "train_args": train_args, "rows": rows,
          "first_over_fastest_later": rows[0]["wall_s"] / later if later else None, **_device_record()}


# Each experiment script's --smoke, with where it writes (a temporary folder), for `bench_smokes`.
SMOKE_OUTPUTS = {"fig_modalities": ("--out", "--work"), "ppo_ground_truth": ("--out", "--work"),
                 "encoder_pipeline": ("--results", "--work")}


def bench_smokes(scripts: list[str], repeats: int, against_o3: bool, experiments: Path = Path("experiments")) -> dict:
  """Wall and CPU seconds of each experiment script's `--smoke` (#7 asks for about a minute on a CPU), each in a
  fresh process writing into a temporary folder. A script asks XLA for -O0 itself (experiments/smoke_flags.py);
  `against_o3` runs each a second time with XLA_FLAGS forcing -O3, right after it, so the two share the machine's
  load of the moment. The repeats take turns in the same way."""
  import os
  import resource
  import subprocess
  import tempfile

  def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime

  if "xla_backend_optimization_level" in os.environ.get("XLA_FLAGS", ""):
    # The script would keep that level (smoke_flags), and the rows would be labelled -O0 wrongly.
    raise ValueError("XLA_FLAGS sets --xla_backend_optimization_level already; bench smokes sets each run's level "
                     "itself: unset it")
  rows = []
  for repeat in range(repeats):
    for name in scripts:
      for level in (None, 3) if against_o3 else (None,):
        env = dict(os.environ)
        if level is not None:
          env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} --xla_backend_optimization_level={level}".strip()
        with tempfile.TemporaryDirectory(prefix=f"eden_jax_bench_smoke_{name}_") as tmp:
          out, work = SMOKE_OUTPUTS[name]
          cmd = [sys.executable, str(experiments / f"{name}.py"), "--smoke", out, f"{tmp}/out", work, f"{tmp}/work"]
          cpu0, t0 = children_cpu(), time.perf_counter()
          done = subprocess.run(cmd, env=env, capture_output=True, text=True)
          wall, cpu = time.perf_counter() - t0, children_cpu() - cpu0
        if done.returncode != 0:
          raise RuntimeError(f"{' '.join(cmd)} exited {done.returncode}:\n{done.stderr[-2000:]}")
        rows.append({"script": name, "repeat": repeat, "xla_opt_level": 0 if level is None else level,
                     "wall_s": wall, "cpu_s": cpu})
  summary = {}
  for r in rows:
    s = summary.setdefault(f"{r['script']} -O{r['xla_opt_level']}", {"wall_s": [], "cpu_s": []})
    s["wall_s"].append(r["wall_s"])
    s["cpu_s"].append(r["cpu_s"])
  return {"bench": "smokes", "target_wall_s": 60, "rows": rows, "summary": {
      k: {"wall_s_min": min(v["wall_s"]), "wall_s_max": max(v["wall_s"]), "cpu_s_min": min(v["cpu_s"]),
          "cpu_s_max": max(v["cpu_s"])} for k, v in summary.items()}, **_device_record()}


def bench_controller(export_dir: Path, steps: int, warmup: int = 200) -> dict:
  """Latency of `eden_jax.deploy.Controller.step` (one robot, one call a control period) on the exported run in
  `export_dir`: p50, p99 and max over `steps` timed calls after `warmup`, sensors of the card's shapes (an
  episode of readings drawn once: the graphs' cost does not depend on their values), and the files' sizes."""
  import numpy as np

  from eden_jax.deploy import Controller

  ctl = Controller(export_dir)
  card = ctl.card
  rng = np.random.default_rng(0)
  sizes = ctl.sizes

  def reading(t):
    s = {"velocity": rng.uniform(-0.5, 0.5, 2), "pose": np.array([1.0 + 0.01 * t, 2.0, 0.1 * t])}
    if ctl.encoder is not None:
      s.update({n: rng.uniform(-1, 1, ctl.encoder["input_size"] - 2) for n in ctl.encoder["inputs"] if n != "velocity"})
    if "detector" in ctl.parts:
      s["detector"] = float(rng.uniform(-1, 1)) if t % 2 else None
    if "lidar" in ctl.parts:
      s["lidar"] = rng.uniform(0.1, 6.0, sizes["lidar"])
    if card["image_shape"] is not None:
      s["image"] = rng.integers(0, 256, card["image_shape"], dtype=np.uint8)
    return s

  readings = [reading(t) for t in range(64)]
  ctl.reset(start_pose=[1.0, 2.0, 0.0])
  for t in range(warmup):
    ctl.step(readings[t % 64])
  times = np.empty(steps)
  for t in range(steps):
    t0 = time.perf_counter()
    ctl.step(readings[t % 64])
    times[t] = time.perf_counter() - t0
  us = times * 1e6
  import onnxruntime

  return {**_device_record(), "benchmark": "deploy.Controller.step latency (numpy + onnxruntime, one thread)",
          "export_dir": str(export_dir), "scene": card["scene"], "modality": card["modality"],
          "policy": card["policy"], "encoder": card["encoder"] is not None, "steps": steps, "warmup": warmup,
          "onnxruntime": onnxruntime.__version__,
          "p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)), "max_us": float(us.max()),
          "mean_us": float(us.mean()),
          "files_bytes": {f: (Path(export_dir) / f).stat().st_size for f in card["files"].values()}}


def bench_solve(scene: str, modality: str, threshold: float, eval_every: int, episodes: int, max_iterations: int,
                seed: int, overrides: dict) -> dict:
  """Cold time to a solved floorplan: in this process, with jax's persistent compilation cache off, from the
  process's start to the first evaluation whose success over `episodes` test episodes reaches `threshold`.

  One compiled program: a `lax.while_loop` whose body trains `eval_every` PPO iterations of one seed and then runs
  the deterministic evaluation (the run's own episode runner, inside the program), until the threshold or
  `max_iterations`. Records the seconds to each stage (imports, the trainer, init, compiling, the solve) and the
  success after every evaluation."""
  jax.config.update("jax_enable_compilation_cache", False)  # cold: every program compiled in this process
  t_import = _time.perf_counter() - _T0
  from eden_jax.evaluation import make_episode_runner
  from eden_jax.ppo.build import build_trainer
  from eden_jax.ppo.hparams import HParams

  t = _time.perf_counter()
  cfg = solve_config(scene, modality, seed, overrides)
  tr = build_trainer(cfg)
  runner = make_episode_runner(tr, episodes, num_trajectories=1)
  chunks = -(-max_iterations // eval_every)
  t_build = _time.perf_counter() - t
  hp = HParams.of(cfg)

  def solve(ts, key):
    def body(c):
      ts, i, _, curve = c
      ts, _ = jax.lax.scan(lambda s, _: tr.iteration(s, hp), ts, None, length=eval_every)
      success = jnp.mean(runner(ts.params, ts.normalizer, jax.random.fold_in(key, i))["success"])
      return ts, i + 1, success, curve.at[i].set(success)

    cond = lambda c: (c[1] < chunks) & (c[2] < threshold)
    init = (ts, jnp.int32(0), jnp.float32(0.0), jnp.full((chunks,), jnp.nan, jnp.float32))
    ts, i, success, curve = jax.lax.while_loop(cond, body, init)
    return i, success, curve

  t = _time.perf_counter()
  ts = jax.jit(tr.init)(jax.random.PRNGKey(seed))
  jax.block_until_ready(ts)
  t_init = _time.perf_counter() - t
  t = _time.perf_counter()
  program = jax.jit(solve).lower(ts, jax.random.PRNGKey(seed + 1)).compile()
  t_compile = _time.perf_counter() - t
  t = _time.perf_counter()
  i, success, curve = jax.device_get(program(ts, jax.random.PRNGKey(seed + 1)))
  t_solve = _time.perf_counter() - t
  steps_per_chunk = eval_every * cfg.ppo.batch_size
  return {**_device_record(), "bench": "solve", "scene": scene, "modality": modality, "seed": seed,
          "threshold": threshold, "episodes": episodes, "eval_every_iterations": eval_every,
          "max_iterations": chunks * eval_every, "config": cfg.flat(),
          "solved": bool(success >= threshold), "final_success": float(success), "evaluations": int(i),
          "env_steps": int(i) * steps_per_chunk,
          "success_curve": [{"env_steps": (k + 1) * steps_per_chunk, "success": float(v)}
                            for k, v in enumerate(curve) if v == v],  # NaN: not reached
          "seconds": {"imports": t_import, "build": t_build, "init": t_init, "compile": t_compile, "solve": t_solve,
                      "total": _time.perf_counter() - _T0}}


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
  e.add_argument("--sensors", choices=("modality", "vector", "all", "encoder"), default="modality",
                 help="'all': also compute every other sensor each step (into info), the camera's visual features "
                      "included; 'vector': all but those; 'encoder': also the online encoder's inputs (landmarks, "
                      "velocity). The record names the sensors computed")
  e.add_argument("--repeats", type=int, default=5)
  e.add_argument("--physics", action="store_true", help="the high-fidelity tier: the base moved by mjx.step")
  e.add_argument("--out", type=Path, default=None, help="JSON file (default: experiments/results/bench_env_<device>.json)")
  t = sub.add_parser("train", help="env steps/s of the whole PPO training loop")
  t.add_argument("--preset", default="fast", choices=PRESETS)
  t.add_argument("--scene", default="complex_room")
  t.add_argument("--modality", default="grid")
  t.add_argument("--num-seeds", type=int, default=1)
  t.add_argument("--iterations", type=int, default=10, help="training iterations per timed call")
  t.add_argument("--repeats", type=int, default=3)
  t.add_argument("--num-envs", type=int, default=None)
  t.add_argument("--cnn-dtype", default=None, choices=("float32", "bfloat16"),
                 help="image modality (default: the preset's)")
  t.add_argument("--cnn-space-to-depth", action=argparse.BooleanOptionalAction, default=None,
                 help="image modality (default: the preset's)")
  t.add_argument("--cnn-kernel-grad", default=None, choices=KERNEL_GRADS,
                 help="image modality: how the CNN's kernel gradients are computed (default: the preset's, auto)")
  t.add_argument("--epochs", type=int, default=None, help="PPO epochs per iteration (default: the preset's)")
  t.add_argument("--seed-loop", default=None, choices=SEED_LOOPS,
                 help="how the program computes --num-seeds seeds: vmap (batched) or map (in turn); "
                      "default: the preset's")
  t.add_argument("--out", type=Path, default=None)
  rc = sub.add_parser("recurrent", help="the recurrent policy's training loop (paper preset, an office) per unroll "
                                        "of its LSTM scan")
  rc.add_argument("--scene", default="office_complex")
  rc.add_argument("--unrolls", type=int, nargs="+", default=[1, 4, 16])
  rc.add_argument("--num-seeds", type=int, default=5)
  rc.add_argument("--iterations", type=int, default=1)
  rc.add_argument("--repeats", type=int, default=2)
  rc.add_argument("--physics", action=argparse.BooleanOptionalAction, default=False,
                  help="the physics tier (default: the kinematic one)")
  rc.add_argument("--control-period", type=float, default=1.0)
  rc.add_argument("--out", type=Path, default=None)
  r = sub.add_parser("render", help="camera frames/s (vmapped ray-cast renders)")
  r.add_argument("--scene", default="complex_room")
  r.add_argument("--num-envs", type=int, nargs="+", default=[256])
  r.add_argument("--frames", type=int, default=20, help="frames per env per timed scan")
  r.add_argument("--size", type=int, default=96)
  r.add_argument("--repeats", type=int, default=3)
  r.add_argument("--out", type=Path, default=None)
  sc = sub.add_parser("scale", help="training env steps/s against the number of devices (data parallel)")
  sc.add_argument("--preset", default="fast", choices=PRESETS)
  sc.add_argument("--scene", default="complex_room")
  sc.add_argument("--modality", default="grid")
  sc.add_argument("--devices", type=int, nargs="+", default=None,
                  help="device counts (default: 1, 2, 4, ... up to all; on a CPU force devices with "
                       "XLA_FLAGS=--xla_force_host_platform_device_count=N)")
  sc.add_argument("--shard", default="envs", choices=("envs", "seeds"))
  sc.add_argument("--scaling", default="weak", choices=("weak", "strong"),
                  help="weak: the one-device batch per device; strong: the same global batch")
  sc.add_argument("--num-envs", type=int, default=None, help="envs of the one-device run (default: the preset's)")
  sc.add_argument("--iterations", type=int, default=5)
  sc.add_argument("--repeats", type=int, default=3)
  sc.add_argument("--out", type=Path, default=None)
  o = sub.add_parser("online", help="the online encoder's cost: train steps/s with it and without, same settings")
  o.add_argument("--preset", default="fast", choices=PRESETS)
  o.add_argument("--scene", default="complex_room")
  o.add_argument("--num-seeds", type=int, default=1)
  o.add_argument("--iterations", type=int, default=10)
  o.add_argument("--repeats", type=int, default=3)
  o.add_argument("--num-envs", type=int, default=None)
  o.add_argument("--settings", nargs="+", default=["0:1:1"], metavar="ENVS:EPOCHS:MINIBATCHES[:EXPLORE]",
                 help="encoder-update settings to time against one ground-truth baseline (ENVS 0: all policy "
                      "envs; EXPLORE: encoder-explore-envs, default 0)")
  o.add_argument("--encoder-rl-grad", action="store_true")
  o.add_argument("--out", type=Path, default=None)
  cp = sub.add_parser("control-period", help="the physics tier's cost and stability per control period and "
                                             "physics timestep (random actions)")
  cp.add_argument("--scene", default="office_complex")
  cp.add_argument("--periods", type=float, nargs="+", default=[0.05, 1.0])
  cp.add_argument("--timesteps", type=float, nargs="+", default=[0.01, 0.02, 0.05, 0.1])
  cp.add_argument("--num-envs", type=int, default=64)
  cp.add_argument("--steps", type=int, default=50)
  cp.add_argument("--out", type=Path, default=None)
  c = sub.add_parser("cache", help="the same training run in fresh processes sharing one empty compilation cache: "
                                   "wall time of the first (compiles) against the later ones (load)")
  c.add_argument("--train-args", default="--scene office_open --physics --lidar --num-envs 16 --rollout-length 16 --minibatch-size 64 "
                                         "--total-steps 1024 --eval-episodes 4",
                 help="options of python -m eden_jax.train for each process (one string; --run-dir is added)")
  c.add_argument("--processes", type=int, default=2)
  c.add_argument("--out", type=Path, default=None)
  sm = sub.add_parser("smokes", help="wall and CPU seconds of each experiment script's --smoke (run from the repo root)")
  sm.add_argument("--scripts", nargs="+", default=list(SMOKE_OUTPUTS), choices=list(SMOKE_OUTPUTS))
  sm.add_argument("--repeats", type=int, default=2)
  sm.add_argument("--against-o3", action="store_true",
                  help="also run each with XLA at -O3, right after it (what the smokes' -O0 saves)")
  sm.add_argument("--out", type=Path, default=None)
  so = sub.add_parser("solve", help="cold time to a solved floorplan: from the process's start, no compilation "
                                    "cache, to the first evaluation at the success threshold (one program)")
  so.add_argument("--scene", default="complex_room")
  so.add_argument("--modality", default="grid")
  so.add_argument("--threshold", type=float, default=0.95, help="test success to stop at")
  so.add_argument("--eval-every", type=int, default=20, help="PPO iterations between evaluations")
  so.add_argument("--episodes", type=int, default=1000, help="test episodes per evaluation")
  so.add_argument("--max-iterations", type=int, default=2000)
  so.add_argument("--seed", type=int, default=0)
  so.add_argument("--num-envs", type=int, default=None, help="default: the fast preset's for this backend (CPU 64, "
                                                                "GPU 4,096)")
  so.add_argument("--rollout-length", type=int, default=None, help="default: the fast preset's (CPU 64, GPU 32)")
  so.add_argument("--minibatch-size", type=int, default=None, help="default: the fast preset's (CPU 1,024, "
                                                                    "GPU 16,384)")
  so.add_argument("--out", type=Path, default=None)
  ct = sub.add_parser("controller", help="latency of the exported run's JAX-free controller step (eden_jax.deploy)")
  ct.add_argument("export_dir", type=Path, help="a folder python -m eden_jax.export wrote")
  ct.add_argument("--steps", type=int, default=5000)
  ct.add_argument("--out", type=Path, default=None)
  args = p.parse_args(argv)

  if args.what == "solve":
    if not 0 < args.threshold <= 1 or min(args.eval_every, args.episodes, args.max_iterations) < 1:
      p.error("--threshold must lie in (0, 1] and --eval-every, --episodes, --max-iterations be >= 1")
    from eden_jax.ppo.config import ConfigError

    over = {k: getattr(args, k) for k in ("num_envs", "rollout_length", "minibatch_size")
            if getattr(args, k) is not None}
    try:
      rec = bench_solve(args.scene, args.modality, args.threshold, args.eval_every, args.episodes,
                        args.max_iterations, args.seed, over)
    except ConfigError as e:
      p.error(str(e))
    sec = rec["seconds"]
    print(f"{rec['device']}: {rec['scene']} / {rec['modality']}: {'solved' if rec['solved'] else 'not solved'} "
          f"({rec['final_success']:.1%} after {rec['env_steps']:,} env steps) in {sec['total']:.1f} s from the "
          f"process's start (imports {sec['imports']:.1f}, build {sec['build']:.1f}, init {sec['init']:.1f}, "
          f"compile {sec['compile']:.1f}, solve {sec['solve']:.1f})")
    _write(args.out, f"bench_solve_{rec['scene']}_{rec['modality']}_{device_tag(rec)}", rec)
    return

  if args.what == "controller":
    from eden_jax.deploy import ControllerError

    if args.steps < 100:
      p.error(f"--steps must be >= 100 (a p99), got {args.steps}")
    try:
      rec = bench_controller(args.export_dir, args.steps)
    except ControllerError as e:
      p.error(str(e))
    print(f"{rec['device']}: Controller.step ({rec['scene']} / {rec['modality']}, encoder {rec['encoder']}): "
          f"p50 {rec['p50_us']:.0f} us, p99 {rec['p99_us']:.0f} us over {rec['steps']} steps")
    _write(args.out, f"bench_controller_{rec['scene']}_{rec['modality']}_{device_tag(rec)}", rec)
    return

  if args.what == "smokes":
    if args.repeats < 1:
      p.error(f"--repeats must be >= 1, got {args.repeats}")
    missing = [s for s in args.scripts if not (Path("experiments") / f"{s}.py").is_file()]
    if missing:
      p.error(f"no experiments/{missing[0]}.py here: run it from the repository's root")
    try:
      rec = bench_smokes(args.scripts, args.repeats, args.against_o3)
    except (RuntimeError, ValueError) as e:
      p.error(str(e))
    for k, v in rec["summary"].items():
      print(f"{rec['device']}: {k}: {v['wall_s_min']:.1f}-{v['wall_s_max']:.1f} s wall, "
            f"{v['cpu_s_min']:.0f}-{v['cpu_s_max']:.0f} s CPU")
    _write(args.out, f"bench_smokes_{device_tag(rec)}", rec)
    return

  if args.what == "recurrent":
    if min(args.unrolls) < 1 or args.num_seeds < 1 or args.iterations < 1 or args.repeats < 1:
      p.error("--unrolls, --num-seeds, --iterations and --repeats must be >= 1")
    over = {"physics": args.physics, "control_period": args.control_period,
            **({"physics_timestep": 0.05} if args.physics and args.control_period >= 0.5 else {})}
    rec = bench_recurrent(args.scene, args.unrolls, args.num_seeds, args.iterations, args.repeats, over)
    for r in rec["unrolls"]:
      print(f"{rec['device']}: unroll {r['unroll']}: {r['env_steps_per_s_per_seed']:.0f} env steps/s a seed "
            f"({args.num_seeds} seeds), compile {r['compile_s']:.1f} s")
    _write(args.out, f"bench_recurrent_{args.scene}_{device_tag(rec)}", rec)
    return

  if args.what == "control-period":
    if args.num_envs < 1 or args.steps < 1 or min(args.periods + args.timesteps) <= 0:
      p.error("--num-envs, --steps, --periods and --timesteps must be positive")
    rec = bench_control_period(args.scene, args.periods, args.timesteps, args.num_envs, args.steps)
    for r in rec["rows"]:
      print(f"{rec['device']}: period {r['control_period_s']} s, timestep {r['physics_timestep_s']:.3g} s "
            f"({r['substeps']} substeps): {r['env_steps_per_s']:,.0f} env steps/s, non-finite "
            f"{r['nonfinite_fraction']:.2%}, outside {r['outside_arena_fraction']:.2%}, speed shortfall "
            f"{r['mean_speed_shortfall_free']:.3f}", flush=True)
    _write(args.out, f"bench_control_period_{args.scene}_{device_tag(rec)}", rec)
    return

  if args.what == "cache":
    if args.processes < 1:
      p.error(f"--processes must be >= 1, got {args.processes}")
    import shlex

    try:
      rec = bench_cache(shlex.split(args.train_args), args.processes)
    except RuntimeError as e:
      p.error(str(e))
    for r in rec["rows"]:
      print(f"{rec['device']}: process {r['process']} (PYTHONHASHSEED {r['python_hash_seed']}): {r['wall_s']:.1f} s, "
            f"{r['cache_entries_after']} cache entries after it")
    _write(args.out, f"bench_cache_{device_tag(rec)}", rec)
    return

  if args.what == "render":
    records = []
    for n in args.num_envs:
      if n < 1 or args.size < 1:
        p.error(f"--num-envs and --size must be >= 1, got {n}, {args.size}")
      rec = bench_render(args.scene, n, args.frames, args.size, args.repeats)
      records.append(rec)
      print(f"{rec['device']}: {args.scene} {args.size}x{args.size} N={n}: {rec['frames_per_s']:,.0f} frames/s "
            f"(compile {rec['compile_s']:.1f} s)", flush=True)
    _write(args.out, f"bench_render_{args.scene}_{args.size}_{device_tag(records[0])}", records)
    return

  if args.what == "scale":
    counts = args.devices or [n for n in (1, 2, 4, 8, 16) if n <= jax.device_count()]
    if any(n < 1 or n > jax.device_count() for n in counts):
      p.error(f"--devices {counts}: this machine has {jax.device_count()} device(s) (on a CPU: "
              "XLA_FLAGS=--xla_force_host_platform_device_count=N)")
    over = {} if args.num_envs is None else {"num_envs": args.num_envs}
    try:
      rec = bench_scale(args.preset, args.scene, args.modality, counts, args.iterations, args.repeats, args.shard,
                        args.scaling, over)
    except ValueError as e:
      p.error(str(e))
    for r in rec["rows"]:
      print(f"  {r['devices']} device(s): efficiency {r['scaling_efficiency']:.1%}" if r["scaling_efficiency"]
            is not None else f"  {r['devices']} device(s)")
    _write(args.out, f"bench_scale_{args.preset}_{args.scene}_{args.modality}_{args.shard}_{device_tag(rec)}"
           f"_{max(counts)}dev", rec)
    return

  if args.what == "online":
    over = {} if args.num_envs is None else {"num_envs": args.num_envs}
    settings = []
    for text in args.settings:
      try:
        values = [int(v) for v in text.split(":")]
        if len(values) not in (3, 4):
          raise ValueError
      except ValueError:
        p.error(f"--settings takes ENVS:EPOCHS:MINIBATCHES[:EXPLORE] (e.g. 1024:2:1 or 512:1:1:256), got {text!r}")
      envs, epochs, minibatches, explore = (values + [0])[:4]
      settings.append({"encoder": "online", "encoder_envs": envs, "encoder_epochs": epochs,
                       "encoder_minibatches": minibatches, "encoder_explore_envs": explore,
                       "encoder_rl_grad": args.encoder_rl_grad})
    tag = f"_{args.num_envs}envs" if args.num_envs else ""
    rows: list[dict] = []
    rec = {"bench": "online_encoder_cost", "target_ratio_at_most": 1.5, "ground_truth": None, "settings": rows}
    path = None
    try:
      gt = bench_train(args.preset, args.scene, "grid", args.num_seeds, args.iterations, args.repeats, over)
      rec["ground_truth"] = gt
      stem = f"bench_online_encoder_{args.preset}_{args.scene}{tag}_{device_tag(gt)}"
      print(f"{gt['device']}: ground truth {gt['env_steps_per_s']:,.0f} env steps/s", flush=True)
      for enc in settings:
        on = bench_train(args.preset, args.scene, "grid", args.num_seeds, args.iterations, args.repeats,
                         {**over, **enc})
        # Env steps are the policy's (explorer envs, encoder_explore_envs, step beside them uncounted).
        ratio = gt["env_steps_per_s"] / on["env_steps_per_s"]
        rows.append({**{k: enc[k] for k in ("encoder_envs", "encoder_epochs", "encoder_minibatches",
                                            "encoder_explore_envs")},
                     "time_per_env_step_ratio_online_over_ground_truth": ratio, "online": on})
        print(f"  online encoder envs {enc['encoder_envs'] or 'all'}, epochs {enc['encoder_epochs']}, minibatches "
              f"{enc['encoder_minibatches']}, explorers {enc['encoder_explore_envs']}: {on['env_steps_per_s']:,.0f} "
              f"env steps/s, {ratio:.4f}x the time per env step", flush=True)
        # Written after every setting, so that a run cut by a time limit keeps the settings it measured.
        path = _write(args.out, stem, rec, quiet=True)
    except ValueError as e:
      p.error(str(e))
    if path is not None:
      print(f"wrote {path}")
    return

  if args.what == "train":
    over = {} if args.num_envs is None else {"num_envs": args.num_envs}
    if args.cnn_dtype is not None:
      over["cnn_dtype"] = args.cnn_dtype
    if args.cnn_space_to_depth is not None:
      over["cnn_space_to_depth"] = args.cnn_space_to_depth
    if args.cnn_kernel_grad is not None:
      over["cnn_kernel_grad"] = args.cnn_kernel_grad
    if args.epochs is not None:
      over["epochs"] = args.epochs
    if args.seed_loop is not None:
      over["seed_loop"] = args.seed_loop
    try:
      rec = bench_train(args.preset, args.scene, args.modality, args.num_seeds, args.iterations, args.repeats, over)
    except ValueError as e:
      p.error(str(e))
    variant = "".join(f" {k}={v}" for k, v in over.items())
    print(f"{rec['device']}: train {args.preset} {args.scene} {args.modality}{variant} x{args.num_seeds} seeds: "
          f"{rec['env_steps_per_s']:,.0f} env steps/s (compile {rec['compile_s']:.1f} s), "
          f"networks {rec['network_tflops_achieved']:.2f} TFLOP/s "
          f"({rec['network_fraction_of_default_precision_rate']:.1%} of the default-precision matmul rate); "
          f"rollouts {rec['rollout_fraction']:.0%} of it")
    loop = f"_x{args.num_seeds}_{args.seed_loop}" if args.seed_loop else ""
    _write(args.out, f"bench_train_{args.preset}_{args.scene}_{args.modality}{loop}_{device_tag(rec)}", rec)
    return

  if args.what == "env":
    records = []
    for n in args.num_envs:
      if n < 1:
        p.error(f"--num-envs must be >= 1, got {n}")
      rec = bench_env(args.scene, n, args.steps, args.modality, args.sensors, args.lidar, args.repeats,
                      physics=args.physics)
      records.append(rec)
      print(f"{rec['device']}: {rec['tier']} {args.scene} {args.modality} sensors={args.sensors} N={n}: "
            f"{rec['steps_per_s_median']:,.0f} steps/s (compile {rec['compile_s']:.1f} s)", flush=True)
    tier = "_physics" if args.physics else ""
    _write(args.out, f"bench_env{tier}_{args.scene}_{args.sensors}_{device_tag(records[0])}", records)


if __name__ == "__main__":
  main()
