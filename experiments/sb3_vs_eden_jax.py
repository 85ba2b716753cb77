"""Stable-Baselines3's PPO on eden_jax's env (through `eden_jax.gym`) beside eden_jax's own PPO, with the paper's
hyper-parameters and the same env steps: env steps/s and test success of each.

    pip install -e '.[sb3]'      # stable-baselines3 and the CPU build of torch
    python experiments/sb3_vs_eden_jax.py [--scene open_room] [--steps 204800] [--out experiments/results]

Both train `--steps` env steps on one seed with the paper's PPO settings (`eden_jax.preset("paper")`: 10 envs,
1,024 steps an env a rollout, minibatches of 128, 10 epochs, lr 3e-4, entropy 0.01, gamma 0.99, lambda 0.95,
clip 0.2, gradient norm 0.5, normalized observations), the paper's 128-128-128-64 GELU trunk shared by the actor
and the critic, and the ground-truth grid code. What differs is what each library has: SB3's diagonal Gaussian
(actions clipped to [-1, 1] by the env) against eden_jax's tanh-squashed Gaussian, and SB3's running
observation statistics (VecNormalize) against eden_jax's. Each policy is then tested the same way: 1,000 envs of
`VectorNavEnv` from seed 12345, each one's first episode, deterministic actions; success with its Wilson 95 %
interval. eden_jax's own 1,000-episode evaluation (eval.json) is recorded beside it.

Writes sb3_vs_eden_jax_<scene>_<device>.json into `--out`; `python experiments/report.py` puts it into REPORT.md.
The SB3 adapter below (`SB3VecEnv`) is how SB3 trains any `eden_jax.gym.VectorNavEnv`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import eden_jax  # noqa: E402
import eden_jax.gym  # noqa: E402
from common import device_tag  # noqa: E402
from eden_jax.evaluation import _wilson  # noqa: E402
from eden_jax.machine import cpu_model  # noqa: E402

TEST_ENVS, TEST_SEED = 1000, 12345


def _need_sb3():
  try:
    import stable_baselines3  # noqa: F401
    import torch  # noqa: F401
  except ImportError as e:
    sys.exit(f"error: this script needs stable-baselines3 and torch: pip install -e '.[sb3]' ({e})")


def sb3_vec_env(envs):
  """`envs` (an `eden_jax.gym.VectorNavEnv`) as SB3's VecEnv: SB3 resets finished envs in the same step too, and
  reads the ended episode's last observation from info["terminal_observation"]."""
  from stable_baselines3.common.vec_env import VecEnv

  class SB3VecEnv(VecEnv):
    def __init__(self):
      super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
      self._actions = None

    def reset(self):
      seed = self._seeds[0] if getattr(self, "_seeds", None) and self._seeds[0] is not None else None
      obs, _ = envs.reset(seed=seed)
      self._reset_seeds()
      return obs

    def step_async(self, actions):
      self._actions = np.clip(np.asarray(actions, np.float32), -1.0, 1.0)

    def step_wait(self):
      obs, reward, terminated, truncated, info = envs.step(self._actions)
      done = terminated | truncated
      infos = [{} for _ in range(self.num_envs)]
      for i in np.flatnonzero(done):
        infos[i] = {"terminal_observation": info["final_obs"][i], "TimeLimit.truncated": bool(truncated[i]),
                    "is_success": bool(info["success"][i])}
      return obs, reward, done, infos

    def close(self):
      envs.close()

    def get_attr(self, attr_name, indices=None):
      return [getattr(envs, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name, value, indices=None):
      raise NotImplementedError("the envs share one jitted program; set attributes on the VectorNavEnv")

    def env_method(self, method_name, *args, indices=None, **kwargs):
      raise NotImplementedError("the envs share one jitted program; call methods on the VectorNavEnv")

    def env_is_wrapped(self, wrapper_class, indices=None):
      return [False] * len(self._get_indices(indices))

  return SB3VecEnv()


def first_episode_success(act, scene: str, max_steps: int) -> dict:
  """Success of each of TEST_ENVS envs' first episode under `act(obs [n, d]) -> actions [n, 2]`."""
  envs = eden_jax.gym.VectorNavEnv(scene, TEST_ENVS, max_steps=max_steps)
  obs, _ = envs.reset(seed=TEST_SEED)
  over = np.zeros(TEST_ENVS, bool)
  success = np.zeros(TEST_ENVS, bool)
  steps = np.zeros(TEST_ENVS, np.int64)
  while not over.all():
    obs, _, terminated, truncated, info = envs.step(act(obs))
    fresh = ~over
    steps[fresh] += 1
    success |= fresh & terminated
    over |= terminated | truncated
  n, k = TEST_ENVS, int(success.sum())
  return {"episodes": n, "success_rate": k / n, "ci95_wilson": _wilson(k, n),
          "mean_steps": float(steps.mean())}


def paper_ppo(vec, cfg):
  """SB3's PPO on the VecEnv `vec` with the paper's settings of `cfg` (a `TrainConfig`, `--preset paper`) and the
  paper's trunk (`cfg.network.hidden`, GELU) shared by the actor and the critic heads; torch on the CPU."""
  import torch
  from stable_baselines3 import PPO
  from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

  hidden = tuple(cfg.network.hidden)

  class Trunk(BaseFeaturesExtractor):
    """The paper's trunk, shared by the actor and the critic heads (net_arch=[])."""

    def __init__(self, space):
      super().__init__(space, hidden[-1])
      layers, width = [], space.shape[0]
      for h in hidden:
        layers += [torch.nn.Linear(width, h), torch.nn.GELU()]
        width = h
      self.net = torch.nn.Sequential(*layers)

    def forward(self, obs):
      return self.net(obs)

  p = cfg.ppo
  return PPO("MlpPolicy", vec, n_steps=p.rollout_length, batch_size=p.minibatch_size, n_epochs=p.epochs,
             learning_rate=p.learning_rate, ent_coef=p.entropy_coef, vf_coef=p.vf_coef, gamma=p.gamma,
             gae_lambda=p.gae_lambda, clip_range=p.clip_eps, max_grad_norm=p.max_grad_norm, seed=p.seed,
             policy_kwargs={"features_extractor_class": Trunk, "net_arch": [], "activation_fn": torch.nn.GELU},
             device="cpu", verbose=0)


def train_sb3(scene: str, steps: int, cfg) -> dict:
  import torch
  from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

  torch.set_num_threads(max(1, torch.get_num_threads()))
  p = cfg.ppo
  envs = eden_jax.gym.VectorNavEnv(scene, p.num_envs, max_steps=cfg.env.max_steps)
  vec = VecNormalize(VecMonitor(sb3_vec_env(envs)), norm_obs=True, norm_reward=False, gamma=p.gamma)
  vec.seed(p.seed)
  model = paper_ppo(vec, cfg)
  t0 = time.perf_counter()
  model.learn(total_timesteps=steps)
  wall = time.perf_counter() - t0
  vec.training = False

  def act(obs):
    return model.predict(vec.normalize_obs(obs), deterministic=True)[0]

  return {"wall_s": wall, "env_steps": int(model.num_timesteps), "env_steps_per_s": model.num_timesteps / wall,
          "test": first_episode_success(act, scene, cfg.env.max_steps), "torch": torch.__version__,
          "torch_threads": torch.get_num_threads()}


def train_eden_jax(scene: str, steps: int, cfg, run_dir: Path) -> dict:
  t0 = time.perf_counter()
  result = eden_jax.train(cfg.override(total_steps=steps, run_dir=str(run_dir)))
  wall = time.perf_counter() - t0
  rows = [json.loads(l) for l in (run_dir / "metrics.jsonl").read_text().splitlines() if l.strip()]
  sps = [r["perf/sps_per_seed"] for r in rows if "perf/sps_per_seed" in r][1:]  # the first call compiles
  act_one = result.policy()
  act = jax.jit(jax.vmap(lambda o: act_one(o)))
  return {"wall_s_with_compile_and_eval": wall, "env_steps": int(result.run.step),
          "env_steps_per_s": float(np.mean(sps)) if sps else None,
          "compile_s": next((r["perf/compile_s"] for r in rows if "perf/compile_s" in r), None),
          "test": first_episode_success(lambda o: np.asarray(act(o)), scene, cfg.env.max_steps),
          "eval_json": {"success_rate": result.eval["per_seed"][0]["success_rate"],
                        "episodes": result.eval["per_seed"][0]["episodes"]}}


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--scene", default="open_room")
  ap.add_argument("--steps", type=int, default=204_800, help="env steps each library trains (default 20 rollouts)")
  ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
  ap.add_argument("--run-dir", type=Path, default=Path("runs/sb3_vs_eden_jax"))
  args = ap.parse_args(argv)
  _need_sb3()
  cfg = eden_jax.preset("paper", scene=args.scene)
  rec = {"experiment": "sb3_vs_eden_jax", "scene": args.scene, "modality": cfg.env.modality,
         "steps": args.steps, "ppo": json.loads(cfg.to_json())["ppo"], "hidden": list(cfg.network.hidden),
         "test": f"{TEST_ENVS} envs' first episodes from seed {TEST_SEED}, deterministic actions",
         "device": device_tag(), "cpu_model": cpu_model()}
  print(f"eden_jax PPO, {args.steps:,} env steps ...", flush=True)
  rec["eden_jax"] = train_eden_jax(args.scene, args.steps, cfg, args.run_dir)
  print(json.dumps(rec["eden_jax"]), flush=True)
  print(f"SB3 PPO, {args.steps:,} env steps ...", flush=True)
  import stable_baselines3

  rec["sb3"] = train_sb3(args.scene, args.steps, cfg)
  rec["sb3"]["version"] = stable_baselines3.__version__
  print(json.dumps(rec["sb3"]), flush=True)
  rec["speedup"] = rec["eden_jax"]["env_steps_per_s"] / rec["sb3"]["env_steps_per_s"]
  args.out.mkdir(parents=True, exist_ok=True)
  path = args.out / f"sb3_vs_eden_jax_{args.scene}_{rec['device']}.json"
  path.write_text(json.dumps(rec, indent=1) + "\n")
  print(f"wrote {path}: eden_jax {rec['eden_jax']['env_steps_per_s']:.0f} env steps/s, success "
        f"{rec['eden_jax']['test']['success_rate']:.1%}; SB3 {rec['sb3']['env_steps_per_s']:.0f} env steps/s, success "
        f"{rec['sb3']['test']['success_rate']:.1%}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
