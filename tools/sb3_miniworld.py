"""The original stack beside eden_jax on this machine: Stable-Baselines3's PPO training in MiniWorld, then
eden_jax's fast preset, one after the other in one run; env steps per second of each and their ratio.

    pip install -e '.[miniworld]'     # stable-baselines3, MiniWorld (+ pyglet 1.5), the CPU build of torch
    python tools/sb3_miniworld.py [--sb3-steps 20480] [--vec-env dummy] [--out experiments/results]

**The SB3 side** is what the paper trained with: a MiniWorld env (`EdenComplexRoom`, MiniWorld 2.1's own
rooms, portals, wall-segment collision test and per-step 80x60 camera render, on an EGL context, so no screen is
needed) with complex_room's layout, read from eden_jax's scene (four 5 m rooms, doors D1, D2, D3 of 1.2 m,
the goal at (7.5, 2.5), success within 0.6 m), the paper's motion scheme (v <- clip(v + beta a, -1, 1), an arc
of v v_max and w w_max; a move that collides is rejected and its linear velocity zeroed, as in eden_jax), its
rewards (-0.01 a step, -0.1 a collision, 1 - 0.2 steps / max_steps at the goal) and its 400-step episodes; the
policy reads the ground-truth grid code (72 cells, NumPy), the head direction and the velocity, eden_jax's grid
observation. SB3's PPO has the paper's settings (10 envs, rollout 1,024, minibatch 128, 10 epochs, lr 3e-4, ...,
VecNormalize) and the paper's 128-128-128-64 GELU trunk shared by actor and critic; torch on the CPU.
`--no-render` drops MiniWorld's per-step camera frame (which the grid policy does not read) to show what the
renderer costs; the ratio is always taken against the rendering env, MiniWorld's own `step`.

**The eden_jax side** is `eden_jax.bench.bench_train` of the fast preset (complex_room, grid, one seed),
compiled first, timed after a warm-up.

`--pairs N` measures the two one after the other N times: each pair's ratio is taken within the pair (this
machine's speed drifts by tens of percent between minutes), and the record's ratio is the median of them.
Writes sb3_miniworld_<device>.json into `--out`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))  # sb3_vs_eden_jax.paper_ppo

SCENE = "complex_room"


def _need_extras():
  headless_pyglet()
  try:
    import miniworld  # noqa: F401
    import stable_baselines3  # noqa: F401
    import torch  # noqa: F401
  except Exception as e:  # ImportError, or pyglet's NoSuchDisplayException without the headless option
    sys.exit(f"error: this tool needs stable-baselines3, miniworld and torch: pip install -e '.[miniworld]' ({e!r})")


def headless_pyglet():
  """pyglet on an EGL pbuffer instead of an X display: pyglet reads PYGLET_HEADLESS when it is first imported
  (here, and in SubprocVecEnv's children, which inherit the variable)."""
  os.environ["PYGLET_HEADLESS"] = "true"


def make_env_class():
  """The MiniWorld env class (built here, after pyglet is set headless)."""
  import gymnasium as gym
  from miniworld.entity import Box
  from miniworld.miniworld import MiniWorldEnv

  from eden_jax import gridcode
  from eden_jax.envs.nav_env import EnvConfig
  from eden_jax.scenes import load_scene

  scene = load_scene(SCENE)
  env_cfg = EnvConfig()
  cells = gridcode.make_grid_cells(gridcode.GridCodeConfig(max_spacing=scene.grid_max_spacing))
  goal = np.asarray(scene.goal_xy, np.float64)
  doors = {d["name"]: d for d in json.loads(scene.json_path.read_text())["doors"]}  # centres and widths
  half = 0.05  # half thickness of the interior walls (MiniWorld's rooms are this far from the wall line)

  class EdenComplexRoom(MiniWorldEnv):
    """complex_room in MiniWorld: x is MiniWorld's x, y is -z (MiniWorld's heading dir turns the same way)."""

    def __init__(self, render: bool = True, **kwargs):
      self.render_frames = render
      self.v_max, self.w_max = float(scene.v_max), float(scene.w_max)
      self.beta = np.array([env_cfg.beta_v, env_cfg.beta_w])
      super().__init__(max_episode_steps=int(env_cfg.max_steps or scene.max_steps), **kwargs)
      size = cells.wave_vectors.shape[0] + 4
      self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
      self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)

    def _gen_world(self):
      lo, mid, hi = 0.0, 5.0, 10.0
      z = lambda y: -y
      ll = self.add_rect_room(min_x=lo, max_x=mid - half, min_z=z(mid - half), max_z=z(lo))
      lr = self.add_rect_room(min_x=mid + half, max_x=hi, min_z=z(mid - half), max_z=z(lo))
      ul = self.add_rect_room(min_x=lo, max_x=mid - half, min_z=z(hi), max_z=z(mid + half))
      ur = self.add_rect_room(min_x=mid + half, max_x=hi, min_z=z(hi), max_z=z(mid + half))
      d1, d2, d3 = (doors[n] for n in ("D1", "D2", "D3"))
      w = lambda d: d["width"] / 2
      self.connect_rooms(ul, ur, min_z=z(d1["centre"][1] + w(d1)), max_z=z(d1["centre"][1] - w(d1)), max_y=2.2)
      self.connect_rooms(ll, ul, min_x=d2["centre"][0] - w(d2), max_x=d2["centre"][0] + w(d2), max_y=2.2)
      self.connect_rooms(ll, lr, min_z=z(d3["centre"][1] + w(d3)), max_z=z(d3["centre"][1] - w(d3)), max_y=2.2)
      self.goal = self.place_entity(Box(color="red", size=0.5), pos=np.array([goal[0], 0.0, -goal[1]]), dir=0.0)
      self.goal.radius = 0.0  # drawn, not an obstacle: eden_jax's goal geom has no contacts (contype 0)
      self.agent.radius = float(scene.agent_radius)
      self.place_agent()
      self.vel = np.zeros(2)
      self.measured = np.zeros(2)

    def _xy(self):
      return np.array([self.agent.pos[0], -self.agent.pos[2]])

    def _obs(self):
      xy, th = self._xy(), self.agent.dir
      phase = np.einsum("ckd,d->ck", cells.wave_vectors, xy) - cells.offsets
      code = np.maximum(np.cos(phase).sum(-1), 0.0) / 3.0
      return np.concatenate([code, [math.sin(th), math.cos(th)], self.measured]).astype(np.float32)

    def reset(self, *, seed=None, options=None):
      super().reset(seed=seed, options=options)
      return self._obs(), {}

    def step(self, action):
      self.step_count += 1
      a = np.clip(np.nan_to_num(np.asarray(action, np.float64)), -1.0, 1.0)
      vel = np.clip(self.vel + self.beta * a, -1.0, 1.0)
      v, w = vel[0] * self.v_max, vel[1] * self.w_max
      x0, y0, th0 = *self._xy(), self.agent.dir
      n = max(1, math.ceil(self.v_max / self.agent.radius))  # points along the arc, as eden_jax checks
      collided = False
      for s in np.arange(1, n + 1) / n:  # the chord of an arc of length s v turning s w
        chord = s * v * np.sinc(s * w / (2 * math.pi))
        mid = th0 + s * w / 2
        p = np.array([x0 + chord * math.cos(mid), 0.0, -(y0 + chord * math.sin(mid))])
        if self.intersect(self.agent, p, self.agent.radius):
          collided = True
          break
      if collided:
        vel[0] = 0.0
        self.measured = np.zeros(2)
      else:
        self.agent.pos = p
        self.agent.dir = (th0 + w + math.pi) % (2 * math.pi) - math.pi
        self.measured = vel.copy()
      self.vel = vel
      if self.render_frames:
        self.render_obs()  # MiniWorld's step renders the agent's camera frame every step
      success = bool(np.linalg.norm(self._xy() - goal) <= scene.success_radius)
      truncated = self.step_count >= self.max_episode_steps and not success
      reward = env_cfg.reward_step + env_cfg.reward_collision * collided
      if success:
        reward += env_cfg.reward_goal - env_cfg.goal_time_penalty * self.step_count / self.max_episode_steps
      return self._obs(), float(reward), success, truncated, {"is_success": success}

  return EdenComplexRoom


def train_sb3(steps: int, vec_env: str, render: bool) -> dict:
  """SB3's PPO with the paper's settings (`sb3_vs_eden_jax.paper_ppo`) on `EdenComplexRoom`: env steps/s over
  `steps` env steps."""
  headless_pyglet()
  from importlib.metadata import version

  import torch
  from sb3_vs_eden_jax import paper_ppo
  from stable_baselines3.common.env_util import make_vec_env
  from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

  import eden_jax

  cfg = eden_jax.preset("paper", scene=SCENE)
  p = cfg.ppo
  vec_cls = SubprocVecEnv if vec_env == "subproc" else DummyVecEnv
  kwargs = {"start_method": "spawn"} if vec_env == "subproc" else None  # fork would copy JAX's threads: it hangs
  vec = make_vec_env(make_env_class(), n_envs=p.num_envs, seed=p.seed, env_kwargs={"render": render},
                     vec_env_cls=vec_cls, vec_env_kwargs=kwargs)
  model = paper_ppo(VecNormalize(vec, norm_obs=True, norm_reward=False, gamma=p.gamma), cfg)
  t0 = time.perf_counter()
  model.learn(total_timesteps=steps)
  wall = time.perf_counter() - t0
  vec.close()
  return {"env_steps": int(model.num_timesteps), "wall_s": wall, "env_steps_per_s": model.num_timesteps / wall,
          "vec_env": vec_env, "render_every_step": render, "num_envs": p.num_envs,
          "ppo": json.loads(cfg.to_json())["ppo"],
          "versions": {"stable_baselines3": version("stable-baselines3"), "torch": torch.__version__,
                       "miniworld": version("miniworld"), "torch_threads": torch.get_num_threads()}}


def eden_jax_fast(iterations: int, repeats: int) -> dict:
  from eden_jax.bench import bench_train

  r = bench_train("fast", SCENE, "grid", 1, iterations, repeats, {})
  keep = ("compile_s", "seconds_median", "env_steps_per_s", "env_steps_per_call", "rollout_fraction", "device",
          "platform", "cpu_count", "cpu_model", "versions")
  return {"preset": "fast", "num_envs": r["config"]["num_envs"], **{k: r[k] for k in keep}}


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--sb3-steps", type=int, default=20_480, help="env steps SB3 trains (default: 2 PPO iterations)")
  ap.add_argument("--vec-env", choices=("dummy", "subproc"), default="dummy",
                  help="SB3's vectorization: the 10 envs in this process (dummy) or one process each (subproc)")
  ap.add_argument("--no-render", action="store_true", help="skip MiniWorld's per-step camera frame (also measured)")
  ap.add_argument("--iterations", type=int, default=10, help="eden_jax: training iterations per timed call")
  ap.add_argument("--repeats", type=int, default=3)
  ap.add_argument("--pairs", type=int, default=1,
                  help="measure SB3 + MiniWorld, then eden_jax, this many times in turn (the machine's speed drifts: "
                       "each pair's ratio is taken within the pair, and the record's ratio is their median)")
  ap.add_argument("--out", type=Path, default=Path("experiments/results"))
  args = ap.parse_args(argv)
  if min(args.sb3_steps, args.iterations, args.repeats, args.pairs) <= 0:
    ap.error("--sb3-steps, --iterations, --repeats and --pairs must be positive")
  _need_extras()
  rec = {"tool": "sb3_miniworld", "scene": SCENE, "modality": "grid"}
  pairs = []
  for i in range(args.pairs):
    print(f"pair {i + 1} of {args.pairs}: SB3 + MiniWorld ({args.vec_env}), {args.sb3_steps:,} env steps ...", flush=True)
    pair = {"sb3_miniworld": train_sb3(args.sb3_steps, args.vec_env, render=True)}
    print(f"  {pair['sb3_miniworld']['env_steps_per_s']:,.0f} env steps/s", flush=True)
    if args.no_render:
      pair["sb3_miniworld_no_render"] = train_sb3(args.sb3_steps, args.vec_env, render=False)
      print(f"  without the camera frame: {pair['sb3_miniworld_no_render']['env_steps_per_s']:,.0f} env steps/s")
    print("  eden_jax, fast preset ...", flush=True)
    pair["eden_jax"] = eden_jax_fast(args.iterations, args.repeats)
    pair["ratio"] = pair["eden_jax"]["env_steps_per_s"] / pair["sb3_miniworld"]["env_steps_per_s"]
    print(f"  eden_jax {pair['eden_jax']['env_steps_per_s']:,.0f} env steps/s: {pair['ratio']:.0f}x", flush=True)
    pairs.append(pair)
  # The record's own keys are the pair of the median ratio (the lower middle one for an even count).
  ranked = sorted(range(len(pairs)), key=lambda i: pairs[i]["ratio"])
  rec.update(pairs[ranked[(len(pairs) - 1) // 2]])
  rec["ratio"] = float(np.median([p["ratio"] for p in pairs]))
  if len(pairs) > 1:
    rec["pairs"] = pairs
  dev = rec["eden_jax"]
  tag = f"cpu-{dev['cpu_count']}core" if dev["platform"] == "cpu" else dev["device"].replace(" ", "_")
  args.out.mkdir(parents=True, exist_ok=True)
  path = args.out / f"sb3_miniworld_{tag}.json"
  tmp = path.with_name(path.name + ".tmp")
  tmp.write_text(json.dumps(rec, indent=1) + "\n")
  tmp.replace(path)
  print(f"wrote {path}: " + (f"median of {len(pairs)} pairs {rec['ratio']:.0f}x" if len(pairs) > 1 else
                              f"eden_jax {dev['env_steps_per_s']:,.0f} env steps/s, SB3 + MiniWorld "
                              f"{rec['sb3_miniworld']['env_steps_per_s']:,.0f}: {rec['ratio']:.0f}x"))
  return 0


if __name__ == "__main__":
  sys.exit(main())
