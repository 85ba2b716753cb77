"""Training configuration: a frozen dataclass, its presets, and its validation.

`paper` keeps the paper's numbers (SB3 PPO in MiniWorld: 10 envs, rollout
1024, minibatch 128, 10 epochs, lr 3e-4, entropy 0.01, gamma 0.99, lambda
0.95, clip 0.2, value coefficient 0.5, grad-norm clip 0.5). `fast` keeps the
loss coefficients and uses many envs: thousands on a GPU, a CPU-sized count
on a CPU.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from eden_jax.envs.physics import DEFAULT_CONTROL_PERIOD  # s per env step in the office scenes by default


@dataclasses.dataclass(frozen=True)
class TrainConfig:
  """Everything a training run depends on (saved as config.json in the run directory)."""

  preset: str = "fast"
  """Defaults to start from: paper (the paper's PPO numbers), fast (many envs) or budget (many PPO updates per
  sample, for budgets of a few million env steps such as the offices' 1 M)."""
  scene: str = "open_room"
  """Scene name (open_room, complex_room, ...) or the path of a scene .json."""
  modality: str = "grid"
  """Policy input: grid (ground-truth grid code + heading), position, detector (an ideal goal detector), or
  image (the ray-cast RGB camera, read by the paper's CNN); all get velocity."""
  image_size: int = 96
  """Side of the square camera image (image modality)."""
  cnn_dtype: str = "float32"
  """Compute dtype of the CNN's convolutions and projection (image modality): float32 or bfloat16; parameters,
  heads and losses stay float32."""
  cnn_space_to_depth: bool = False
  """Run the CNN's strided convolutions as stride-1 ones on space-to-depth blocks (image modality; the same
  function, other GPU kernels)."""
  cnn_kernel_grad: str = "auto"
  """How the CNN's kernel gradients are computed (image modality): xla (its backward-filter convolution),
  patches (one matrix product of input patches and output gradient), or auto: patches on a CPU, where XLA's
  is many times slower inside PPO's minibatch loop, xla elsewhere (eden_jax/networks/cnn.py)."""
  detector_miss_rate: float = 0.0
  """Probability that the goal detector misses a visible goal (detector modality)."""
  detector_noise: float = 0.0
  """Std of Gaussian noise on the detected goal's normalized image x (detector modality)."""
  lidar: bool = False
  """Append the 36 LiDAR ranges to the observation."""
  lidar_rays_per_beam: int = 1
  """Rays averaged into each LiDAR beam's sector (the Gazebo setting: e.g. 10)."""
  lidar_noise: float = 0.0
  """Std (m) of Gaussian noise on each LiDAR beam."""
  physics: bool = False
  """The high-fidelity tier: the agent is a Jackal-sized base moved by MJX physics (eden_jax.envs.physics),
  Twist limits 1 m/s and pi/4 rad/s, 0.05 s per step; otherwise the kinematic MiniWorld tier."""
  odometry_noise: float = 0.0
  """Std of Gaussian noise on the velocity reading (physics tier)."""
  position_encoding: str = "appendix"
  """The position modality in one of the paper's two readings: appendix (its RL-policies appendix: "The agent's
  current [x, y] position is normalized with respect to environment bounds and encoded using sine and cosine,
  yielding a final 4-dimensional input vector": sin and cos of each of x and y, scaled to [-pi/2, pi/2], no
  orientation) or heading (its Baselines section: "The raw [x, y] position of the agent, normalized by the
  scenario's maximum bounds, is provided as input alongside a sine and cosine encoding of the agent's
  orientation": [x, y, sin theta, cos theta]). appendix is the default: at the paper's budget it reproduces the
  paper's failing position baseline in complex_room, heading solves it (experiments/REPORT.md). A run written
  before this setting existed reads heading."""
  control_period: float = 0.0
  """Simulated seconds per env step in the office (gazebo-tier) scenes, both tiers; 0: the project's 0.05 s.
  The paper has two readings: its training section "a step size of 0.05 sim_seconds", its movement-scheme
  appendix a step of "approximately one simulated second within Gazebo" (1.0). The motion scheme's
  acceleration is applied once per env step; the Jackal's 1 m/s and pi/4 rad/s become per-step speeds of
  control-period times those (kinematic tier) or a Twist held for control-period seconds (physics tier)."""
  physics_timestep: float = 0.01
  """Seconds per MJX physics step (physics tier): an env step is control-period / physics-timestep of them."""
  total_steps: int = 2_000_000
  """Env steps to train for, per seed."""
  seed: int = 0
  """Seed of the first run; seed i of --num-seeds uses seed + i."""
  num_seeds: int = 1
  """Independent seeds trained in one program (how: --seed-loop)."""
  seed_loop: str = "vmap"
  """How one program computes its seeds: vmap (batched: every step computes all seeds at once; the image
  modality's convolutions become convolutions grouped over the seeds) or map (lax.map: the seeds one after the
  other inside the same compiled program, each at one seed's shapes; one seed is vmapped either way). The same
  numbers either way, up to float rounding; which is faster depends on the device and the modality (python -m
  eden_jax.bench train --seed-loop): the image modality takes map on the CPU and in the GPU's fast preset. map
  runs whole seeds in turn, so it does not go with --shard seeds over several devices."""
  num_envs: int = 64
  """Parallel envs per seed."""
  rollout_length: int = 64
  """Env steps per env per iteration (the rollout buffer is num_envs x rollout_length)."""
  minibatch_size: int = 1024
  """Transitions per gradient step; must divide num_envs x rollout_length."""
  epochs: int = 4
  """Passes over each rollout buffer."""
  learning_rate: float = 3e-4
  """Adam step size."""
  anneal_lr: bool = False
  """Decay the Adam step sizes (the policy's and the online encoder's) linearly from their value to 0 at
  total-steps (CleanRL's anneal-lr): the last updates small, so that the end of a run moves the policy little."""
  entropy_coef: float = 0.01
  """Weight of the entropy bonus."""
  vf_coef: float = 0.5
  """Weight of the value loss."""
  gamma: float = 0.99
  """Discount."""
  gae_lambda: float = 0.95
  """GAE lambda."""
  clip_eps: float = 0.2
  """PPO clip range."""
  max_grad_norm: float = 0.5
  """Global gradient-norm clip."""
  normalize_observations: bool = True
  """Running mean/std normalization of observations (brax running_statistics)."""
  policy: str = "mlp"
  """mlp: the paper's MiniWorld policy (an MLP of --hidden; the CNN for images); recurrent: its Gazebo policy
  (separate actor and critic, each 256, 256, 128 -> LSTM 128 -> 128, 64, tanh; PPO minibatches of whole env
  sequences, minibatch-size a multiple of rollout-length)."""
  hidden: tuple[int, ...] = (128, 128, 128, 64)
  """Widths of the shared MLP trunk."""
  max_steps: int = 0
  """Episode length before truncation; 0: the scene's (400 in MiniWorld, 1,000 in the office scenes)."""
  devices: int = 1
  """Devices of this host (of all hosts, after jax.distributed.initialize) to spread the run over; 0: all of
  them. One device is a mesh of one (eden_jax.ppo.distribute)."""
  shard: str = "envs"
  """How the run is split over --devices: envs (each seed's envs split evenly, gradients averaged across
  devices; the same result as one device) or seeds (whole seeds per device)."""
  iterations_per_call: int = 10
  """Training iterations per compiled call (the outer lax.scan); logs come once per call."""
  checkpoint_every: int = 5
  """Calls between checkpoints (a kill loses at most this much)."""
  eval_every: int = 0
  """Calls between evaluations during training (0: only at the end)."""
  eval_episodes: int = 1000
  """Episodes per evaluation (vmapped, one per env)."""
  run_dir: str = ""
  """Run directory (default: runs/<scene>-<modality>-<time>)."""
  encoder: str = "none"
  """none: the policy reads the ground-truth grid code; online: it reads the grid-cell encoder's prediction,
  and the encoder learns inside the same training iteration (grid modality only)."""
  encoder_arch: str = "miniworld"
  """Encoder architecture: miniworld (the paper's MiniWorld encoder) or gazebo."""
  encoder_init: str = ""
  """Folder of a trained encoder (encoder.json + params.npz) to start the online encoder from."""
  encoder_mix: tuple[float, ...] = (0.1, 0.4)
  """Schedule from ground truth to prediction, as two fractions of total-steps: the policy reads the ground
  truth before the first, the prediction after the second, a linear mix in between."""
  encoder_mix_mode: str = "blend"
  """How the schedule's w mixes: blend (the code read is (1 - w) ground truth + w prediction) or episode
  (each episode reads either the prediction, with probability w, or the ground truth: never a blend of two
  codes)."""
  encoder_input: str = "landmarks"
  """What the encoder reads besides velocity: landmarks (the tag or object-landmark features) or visual (image
  features of the camera: the paper's DINO path, eden_jax.envs.visual_features; --visual-extractor)."""
  visual_extractor: str = "random_patches"
  """The image-feature extractor of --encoder-input visual (random_patches: offline, no weights; DINOv2 must
  be registered by the user, see the README)."""
  encoder_learning_rate: float = 1e-3
  """Adam step size of the encoder's MSE update."""
  encoder_envs: int = 0
  """Policy envs (picked at random each iteration) whose rollout sequences train the encoder; 0: all."""
  encoder_explore_envs: int = 0
  """Envs added to the num-envs policy envs and driven by the paper's random agent (uniformly random
  accelerations, as in `encoder collect`) instead of the policy. Their sequences, long and wandering, train the
  online encoder every iteration beside those of encoder-envs policy envs (short and straight once the policy
  is good: an encoder that only ever saw those fails as soon as an episode leaves them). PPO, total-steps, the
  observation statistics and the train/ metrics count only the policy envs."""
  encoder_epochs: int = 1
  """Passes of the encoder's update over those sequences per iteration."""
  encoder_minibatches: int = 1
  """Gradient steps per pass (the envs split evenly)."""
  encoder_rl_grad: bool = False
  """Let the PPO loss's gradient into the encoder (PPO minibatches become whole env sequences, and the
  encoder's MSE joins the PPO loss instead of a separate update)."""
  encoder_loss_coef: float = 1.0
  """Weight of the encoder's MSE in the joint loss (with encoder-rl-grad)."""

  @property
  def control_period_s(self) -> float:
    """Simulated seconds per env step of an office scene (control-period, 0 meaning the default)."""
    return self.control_period or DEFAULT_CONTROL_PERIOD

  @property
  def physics_substeps(self) -> int:
    """MJX physics steps per env step (physics tier)."""
    return max(1, round(self.control_period_s / self.physics_timestep))

  @property
  def batch_size(self) -> int:
    return self.num_envs * self.rollout_length

  @property
  def seeds(self) -> list[int]:
    """The PRNG seeds of the run's --num-seeds policies: seed, seed + 1, ..."""
    return [self.seed + i for i in range(self.num_seeds)]

  @property
  def total_iterations(self) -> int:
    """Training iterations of a run of total-steps (the last one may pass it)."""
    return -(-self.total_steps // self.batch_size)

  def to_json(self) -> str:
    return json.dumps(dataclasses.asdict(self), indent=1)

  @classmethod
  def from_json(cls, text: str) -> "TrainConfig":
    raw = json.loads(text)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(raw) - names
    if unknown:
      raise ConfigError(f"config.json has unknown fields {sorted(unknown)}")
    raw = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    if raw.get("modality") == "position":
      raw = {**LEGACY_POSITION, **raw}
    return cls(**raw)


# A position run's config.json written before position_encoding existed was trained on the heading reading (the
# only one then); the default became appendix since.
LEGACY_POSITION = {"position_encoding": "heading"}


class ConfigError(ValueError):
  """A config that cannot run; the message says which field and why."""


# Fields that may change when a run is resumed: they change how long or how
# often, never what is computed.
RESUMABLE_CHANGES = ("total_steps", "iterations_per_call", "checkpoint_every", "eval_every", "eval_episodes",
                     "devices", "shard", "seed_loop")  # the layout and seed loop change where and how, not what


# The high-fidelity tier's defaults, for scenes whose table says "tier": "gazebo" (the office scenes): the
# paper's Gazebo agent is moved by physics and every modality reads a sector-averaged LiDAR.
GAZEBO_TIER = dict(physics=True, lidar=True, lidar_rays_per_beam=8)
# ... and in the paper preset its recurrent PPO and its encoder architecture.
GAZEBO_PAPER = dict(policy="recurrent", encoder_arch="gazebo", num_envs=6)  # the paper ran 6 Gazebo envs
# ... and in the fast preset a discount whose horizon spans the offices' paths: they are 100-400 control steps
# of 0.05 s, beyond gamma 0.99's ~100. At 100 M steps (H100, office_complex, grid, 1 seed, 1,000 episodes)
# 0.99 reached 35.7 % (0 % from starts 12 m or more away), 0.998 99.8 % (99 % of those):
# experiments/results/ppo_office_complex_grid_100M_*.
GAZEBO_FAST = dict(gamma=0.998)



PRESETS = ("fast", "paper", "budget")
SEED_LOOPS = ("vmap", "map")


def scene_tier(scene: str) -> str | None:
  """The scene's tier (miniworld | gazebo), or None for a scene that does not load (validate says why)."""
  from eden_jax.scenes import SceneError, load_scene

  try:
    return load_scene(scene).tier
  except SceneError:
    return None


def preset(name: str, platform: str = "cpu", **overrides) -> TrainConfig:
  """The named preset (one of PRESETS) with overrides; `fast` is sized for the platform (cpu | gpu).

  `budget` is for budgets of a few million env steps: the fast preset's 4,096 GPU envs x 32 steps make 1 M
  steps 8 PPO iterations, which leave the offices near chance; 16 envs x 256 steps x 10 epochs of 256-row
  minibatches (245 iterations, 39 k gradient steps) reached 55 % in office_open at 1 M steps with the
  paper's gamma 0.99, and 94.5 % [90.4, 96.9] with gamma 0.995 (200 test episodes, 2-core CPU): at the
  offices' 0.05 s control step a path is 100-300 steps, beyond 0.99's horizon of ~100 steps (0.995: ~200).

  In a gazebo-tier scene (office_open, office_complex) the tier's defaults come first (physics, LiDAR of
  8 rays per beam; in the paper preset the recurrent policy and the gazebo encoder; in the fast preset
  gamma 0.998); explicit overrides (e.g. --no-physics, --gamma 0.99) still win."""
  tier = dict(GAZEBO_TIER) if scene_tier(overrides.get("scene", TrainConfig.scene)) == "gazebo" else {}
  if tier and name == "paper":
    tier.update(GAZEBO_PAPER)
  elif tier and name == "fast":
    tier.update(GAZEBO_FAST)
  merged = {**tier, **overrides}
  if not merged.get("lidar", False) and "lidar_rays_per_beam" not in overrides:
    merged.pop("lidar_rays_per_beam", None)  # --no-lidar leaves no tier LiDAR setting behind
  overrides = merged
  if name == "paper":
    base = dict(num_envs=10, rollout_length=1024, minibatch_size=128, epochs=10, learning_rate=3e-4,
                iterations_per_call=1, checkpoint_every=5, total_steps=1_000_000)
    if overrides.get("policy") == "recurrent":  # the paper's Gazebo recurrent PPO: rollouts of 512 steps
      base.update(rollout_length=512, minibatch_size=1024)
  elif name == "fast":
    if platform == "cpu":
      base = dict(num_envs=64, rollout_length=64, minibatch_size=1024, epochs=4, iterations_per_call=10,
                  total_steps=2_000_000)
    else:
      base = dict(num_envs=4096, rollout_length=32, minibatch_size=16384, epochs=4, iterations_per_call=20,
                  total_steps=50_000_000)
    if overrides.get("modality") == "image":
      # The image modality: 3 PPO epochs (on the H100 318 k env steps/s against 283 k at 4, and 120 M steps
      # still solve the complex room: 99.7 % against 100.0 %); on a GPU the CNN in bfloat16 on space-to-depth
      # blocks (213 k env steps/s against float32's 108 k on the H200). Those runs and benches:
      # experiments/results/ppo_*_room_image_* and bench_train_fast_complex_room_image_*.
      base.update(epochs=3)
      if platform != "cpu":
        base.update(cnn_dtype="bfloat16", cnn_space_to_depth=True)
  elif name == "budget":
    base = dict(num_envs=16, rollout_length=256, minibatch_size=256, epochs=10, iterations_per_call=10,
                total_steps=1_000_000, gamma=0.995)
  else:
    raise ConfigError(f"unknown preset {name!r}; choose {' or '.join(PRESETS)}")
  layout = overrides.get("shard", TrainConfig.shard), overrides.get("devices", TrainConfig.devices)
  if overrides.get("modality") == "image" and (platform == "cpu" or name == "fast") and not _seeds_sharded(*layout):
    # Seeds of the image modality in turn: vmapped, their convolutions become convolutions grouped over the
    # seeds. On the 2-core CPU 2 seeds x 64 envs trained at 245 env steps/s in turn against 102 vmapped (the
    # update 6x slower); on the H200 (fast preset) 5 seeds x 4,096 envs in open_room at 490 k against 126 k (one
    # seed alone: 480 k). experiments/results/bench_train_fast_open_room_image_x*_{cpu-2core,NVIDIA_H200}.json.
    # Unmeasured on a GPU for the small-batch presets (paper, budget: 10-16 envs, latency-bound there, where
    # seeds in turn would add up their latencies), which stay vmapped; so do seeds sharded over devices (a
    # lax.map cannot be split across them).
    base.update(seed_loop="map")
  base.update(overrides)
  return TrainConfig(preset=name, **base)


def _seeds_sharded(shard: str, devices: int) -> bool:
  """Seeds split over several devices (devices 0: all of them), which seed-loop map cannot serve: it computes the
  seeds one after the other."""
  return shard == "seeds" and devices != 1


def validate(cfg: TrainConfig) -> None:
  """Raises ConfigError naming the problem, before anything is built or compiled."""
  from eden_jax.envs import MODALITIES
  from eden_jax.scenes import SceneError, load_scene

  for name in ("total_steps", "num_seeds", "num_envs", "rollout_length", "minibatch_size", "epochs",
               "iterations_per_call", "checkpoint_every", "eval_episodes"):
    if getattr(cfg, name) <= 0:
      raise ConfigError(f"{name.replace('_', '-')} must be positive, got {getattr(cfg, name)}")
  from eden_jax.ppo.distribute import DistributeError, check_layout

  if cfg.devices < 0:
    raise ConfigError(f"devices must be >= 0 (0: all), got {cfg.devices}")
  try:
    check_layout(cfg.num_envs, cfg.num_seeds, cfg.devices or 1, cfg.shard)
  except DistributeError as e:
    raise ConfigError(str(e)) from None
  if cfg.seed_loop not in SEED_LOOPS:
    raise ConfigError(f"unknown seed-loop {cfg.seed_loop!r}; choose {' or '.join(SEED_LOOPS)}")
  if cfg.seed_loop == "map" and _seeds_sharded(cfg.shard, cfg.devices):
    raise ConfigError("seed-loop map computes the seeds one after the other, so shard seeds would leave all "
                      "devices but one idle at each turn: use seed-loop vmap with shard seeds, or shard envs")
  if cfg.eval_every < 0 or cfg.max_steps < 0:
    raise ConfigError(f"eval-every and max-steps must be >= 0, got {cfg.eval_every}, {cfg.max_steps}")
  if any(h <= 0 for h in cfg.hidden):
    raise ConfigError(f"hidden widths must be positive, got {cfg.hidden}")
  if cfg.batch_size % cfg.minibatch_size:
    raise ConfigError(
        f"minibatch-size {cfg.minibatch_size} does not divide the batch num-envs x rollout-length = "
        f"{cfg.num_envs} x {cfg.rollout_length} = {cfg.batch_size}"
    )
  for name in ("learning_rate", "entropy_coef", "vf_coef", "gamma", "gae_lambda", "clip_eps", "max_grad_norm"):
    v = getattr(cfg, name)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
      raise ConfigError(f"{name.replace('_', '-')} must be a number, got {v!r}")
  for name in ("learning_rate", "clip_eps", "max_grad_norm"):
    if not getattr(cfg, name) > 0:
      raise ConfigError(f"{name.replace('_', '-')} must be positive, got {getattr(cfg, name)}")
  for name in ("entropy_coef", "vf_coef"):
    if getattr(cfg, name) < 0:
      raise ConfigError(f"{name.replace('_', '-')} must be >= 0, got {getattr(cfg, name)}")
  for name in ("gamma", "gae_lambda"):
    if not 0 < getattr(cfg, name) <= 1:
      raise ConfigError(f"{name.replace('_', '-')} must lie in (0, 1], got {getattr(cfg, name)}")
  if cfg.modality not in MODALITIES or cfg.modality == "landmarks":
    raise ConfigError(f"unknown modality {cfg.modality!r} for a policy; choose grid, position, detector or image")
  if cfg.modality != "image" and cfg.image_size != 96:
    raise ConfigError(f"image-size applies to the image modality only, not to {cfg.modality!r}")
  if cfg.policy not in ("mlp", "recurrent"):
    raise ConfigError(f"unknown policy {cfg.policy!r}; choose mlp or recurrent")
  if cfg.policy == "recurrent":
    if cfg.modality == "image" or cfg.encoder == "online":
      raise ConfigError("the recurrent policy reads vector observations: not the image modality or --encoder online")
    envs = cfg.minibatch_size // cfg.rollout_length
    if cfg.minibatch_size % cfg.rollout_length or envs == 0 or cfg.num_envs % envs:
      raise ConfigError(
          f"the recurrent policy trains on whole env sequences: minibatch-size {cfg.minibatch_size} must be a "
          f"multiple of rollout-length {cfg.rollout_length} whose quotient divides num-envs {cfg.num_envs}")
  if cfg.lidar_rays_per_beam < 1 or cfg.lidar_noise < 0:
    raise ConfigError(f"lidar-rays-per-beam must be >= 1 and lidar-noise >= 0, got {cfg.lidar_rays_per_beam}, "
                      f"{cfg.lidar_noise}")
  if (cfg.lidar_rays_per_beam != 1 or cfg.lidar_noise) and not cfg.lidar:
    raise ConfigError("lidar-rays-per-beam and lidar-noise apply with --lidar only")
  if cfg.odometry_noise < 0 or (cfg.odometry_noise and not cfg.physics):
    raise ConfigError(f"odometry-noise must be >= 0 and applies to the physics tier only (--physics), got "
                      f"{cfg.odometry_noise}")
  from eden_jax.envs.sensors import POSITION_ENCODINGS

  if cfg.position_encoding not in POSITION_ENCODINGS:
    raise ConfigError(f"unknown position-encoding {cfg.position_encoding!r}; choose {' or '.join(POSITION_ENCODINGS)}")
  if cfg.position_encoding != TrainConfig.position_encoding and cfg.modality != "position":
    raise ConfigError(f"position-encoding applies to the position modality only, not to {cfg.modality!r}")
  if cfg.control_period < 0 or not cfg.physics_timestep > 0:
    raise ConfigError(f"control-period must be >= 0 (0: {DEFAULT_CONTROL_PERIOD} s) and physics-timestep > 0, got "
                      f"{cfg.control_period}, {cfg.physics_timestep}")
  if cfg.physics and abs(cfg.physics_substeps * cfg.physics_timestep - cfg.control_period_s) > 1e-6 * cfg.control_period_s:
    raise ConfigError(f"physics-timestep {cfg.physics_timestep} s does not divide the control period "
                      f"{cfg.control_period_s} s into whole physics steps")
  if cfg.cnn_dtype not in ("float32", "bfloat16"):
    raise ConfigError(f"unknown cnn-dtype {cfg.cnn_dtype!r}; choose float32 or bfloat16")
  from eden_jax.networks.cnn import KERNEL_GRADS

  if cfg.cnn_kernel_grad not in KERNEL_GRADS:
    raise ConfigError(f"unknown cnn-kernel-grad {cfg.cnn_kernel_grad!r}; choose {', '.join(KERNEL_GRADS)}")
  if cfg.modality != "image" and (cfg.cnn_dtype != "float32" or cfg.cnn_space_to_depth or cfg.cnn_kernel_grad != "auto"):
    raise ConfigError(f"cnn-dtype, cnn-space-to-depth and cnn-kernel-grad apply to the image modality only, not to "
                      f"{cfg.modality!r}")
  if cfg.modality != "detector" and (cfg.detector_miss_rate or cfg.detector_noise):
    raise ConfigError(f"detector-miss-rate and detector-noise apply to the detector modality only, "
                      f"not to {cfg.modality!r}")
  if not 0.0 <= cfg.detector_miss_rate <= 1.0 or cfg.detector_noise < 0:
    raise ConfigError(f"detector-miss-rate must lie in [0, 1] and detector-noise be >= 0, got "
                      f"{cfg.detector_miss_rate}, {cfg.detector_noise}")
  if cfg.modality == "image":
    from eden_jax.networks.cnn import check_image_size

    try:
      check_image_size(cfg.image_size, cfg.image_size)
    except ValueError as e:
      raise ConfigError(f"image-size {cfg.image_size}: {e}") from None
  if cfg.preset not in PRESETS:
    raise ConfigError(f"unknown preset {cfg.preset!r}; choose {' or '.join(PRESETS)}")
  try:
    scene = load_scene(cfg.scene)
  except SceneError as e:
    raise ConfigError(str(e)) from None
  if scene.tier != "gazebo" and cfg.control_period:
    raise ConfigError(f"control-period applies to the office (gazebo-tier) scenes, whose steps are simulated "
                      f"seconds; {cfg.scene}'s step is a MiniWorld step")
  if not cfg.physics and cfg.physics_timestep != TrainConfig.physics_timestep:
    raise ConfigError("physics-timestep applies to the physics tier only (--physics)")
  _validate_encoder(cfg)


def _validate_encoder(cfg: TrainConfig) -> None:
  from eden_jax.encoder.online import ARCHITECTURES, ENCODER_INPUTS

  if cfg.encoder not in ("none", "online"):
    raise ConfigError(f"unknown encoder mode {cfg.encoder!r}; choose none or online")
  if cfg.encoder == "none":
    return
  if cfg.modality != "grid":
    raise ConfigError(f"encoder online predicts the grid code: it needs modality grid, not {cfg.modality!r}")
  if cfg.encoder_input not in ENCODER_INPUTS:
    raise ConfigError(f"unknown encoder-input {cfg.encoder_input!r}; choose {', '.join(ENCODER_INPUTS)}")
  if cfg.encoder_input == "visual":
    from eden_jax.envs import visual_features as features

    try:
      features.make(cfg.visual_extractor)
    except ValueError as e:
      raise ConfigError(str(e)) from None
  if cfg.encoder_arch not in ARCHITECTURES:
    raise ConfigError(f"unknown encoder-arch {cfg.encoder_arch!r}; choose {', '.join(ARCHITECTURES)}")
  if len(cfg.encoder_mix) != 2 or not 0.0 <= cfg.encoder_mix[0] <= cfg.encoder_mix[1] <= 1.0:
    raise ConfigError(f"encoder-mix needs two fractions 0 <= begin <= end <= 1, got {cfg.encoder_mix}")
  if cfg.encoder_mix_mode not in ("blend", "episode"):
    raise ConfigError(f"unknown encoder-mix-mode {cfg.encoder_mix_mode!r}; choose blend or episode")
  for name in ("encoder_learning_rate", "encoder_epochs", "encoder_minibatches", "encoder_loss_coef"):
    if not getattr(cfg, name) > 0:
      raise ConfigError(f"{name.replace('_', '-')} must be positive, got {getattr(cfg, name)}")
  explore = cfg.encoder_explore_envs
  if explore < 0:
    raise ConfigError(f"encoder-explore-envs must be 0 or more, got {explore}")
  if explore and (cfg.encoder_rl_grad or cfg.policy != "mlp" or cfg.devices != 1):
    raise ConfigError("encoder-explore-envs works with the separate encoder update, the mlp policy and one "
                      "device (not encoder-rl-grad, not the recurrent policy, not devices > 1 yet)")
  if not 0 <= cfg.encoder_envs <= cfg.num_envs:
    raise ConfigError(f"encoder-envs must be between 0 and num-envs = {cfg.num_envs}, got {cfg.encoder_envs}")
  n = (cfg.encoder_envs or cfg.num_envs) + explore
  if n % cfg.encoder_minibatches:
    raise ConfigError(f"encoder-minibatches {cfg.encoder_minibatches} does not divide the {n} encoder envs"
                      + (f" ({n - explore} policy + {explore} explorer envs)" if explore else ""))
  if cfg.encoder_rl_grad and (cfg.minibatch_size % cfg.rollout_length
                              or cfg.num_envs % (cfg.minibatch_size // cfg.rollout_length)):
    raise ConfigError(
        f"encoder-rl-grad trains on whole env sequences: minibatch-size {cfg.minibatch_size} must be a multiple "
        f"of rollout-length {cfg.rollout_length} whose quotient divides num-envs {cfg.num_envs}")
  if cfg.encoder_init and not Path(cfg.encoder_init).is_dir():
    raise ConfigError(f"encoder-init {cfg.encoder_init} is not a folder (expected encoder.json + params.npz)")


def check_resume(stored: TrainConfig, requested: dict) -> TrainConfig:
  """The stored config with the allowed changes applied; ConfigError for any other change."""
  bad = {k: (getattr(stored, k), v) for k, v in requested.items()
         if k not in RESUMABLE_CHANGES and k != "run_dir" and getattr(stored, k) != v}
  if stored.encoder == "online" and requested.get("total_steps", stored.total_steps) != stored.total_steps:
    raise ConfigError(f"cannot change total-steps ({stored.total_steps} -> {requested['total_steps']}) when "
                      "resuming an encoder-online run: its ground-truth-to-prediction schedule is a fraction "
                      "of total-steps")
  if stored.anneal_lr and requested.get("total_steps", stored.total_steps) != stored.total_steps:
    raise ConfigError(f"cannot change total-steps ({stored.total_steps} -> {requested['total_steps']}) when "
                      "resuming an anneal-lr run: its step sizes decay to 0 at total-steps")
  if bad:
    desc = ", ".join(f"{k.replace('_', '-')}: run has {a!r}, asked {b!r}" for k, (a, b) in bad.items())
    raise ConfigError(f"cannot resume with a different config ({desc}); only "
                      f"{', '.join(x.replace('_', '-') for x in RESUMABLE_CHANGES)} may change")
  return dataclasses.replace(stored, **{k: v for k, v in requested.items() if k in RESUMABLE_CHANGES})


def load_run_config(run_dir: Path) -> TrainConfig:
  path = Path(run_dir) / "config.json"
  if not path.is_file():
    raise ConfigError(f"{run_dir} is not a run directory: no config.json there")
  try:
    return TrainConfig.from_json(path.read_text())
  except (json.JSONDecodeError, TypeError) as e:
    raise ConfigError(f"{path} is unreadable ({e})") from None
