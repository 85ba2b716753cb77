"""The training run's configuration: a tree of the layers' own configs, its presets and its validation.

`TrainConfig` holds `env` (`eden_jax.envs.options.EnvOptions`), `layout` (`eden_jax.scenes.procedural.LayoutOptions`,
read by scene procedural only), `network`
(`eden_jax.networks.config.NetworkConfig`), `ppo` (`PPOConfig`), `run` (`RunConfig`) and `online_encoder`
(`eden_jax.encoder.config.OnlineEncoderConfig`, None when the policy reads the ground-truth code). Each section
validates itself; `validate` adds the rules between sections. The command line, the presets and sweeps name
fields in one flat namespace (``num_envs``, ``encoder_mix``: the flags without dashes), which `from_flat`,
`override` and `flat` translate; config.json holds the tree (a flat config.json of an older run is read too).

`paper` keeps the paper's numbers (SB3 PPO in MiniWorld: 10 envs, rollout
1024, minibatch 128, 10 epochs, lr 3e-4, entropy 0.01, gamma 0.99, lambda
0.95, clip 0.2, value coefficient 0.5, grad-norm clip 0.5). `fast` keeps the
loss coefficients and uses many envs: thousands on a GPU, a CPU-sized count
on a CPU.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

from eden_jax.config_checks import (ConfigError, at_least_zero, finite_number, flat_name, from_dict, no_unknown, one_of,
                                    positive)
from eden_jax.encoder.config import OnlineEncoderConfig
from eden_jax.envs.options import EnvOptions
from eden_jax.networks.config import NetworkConfig
from eden_jax.scenes.procedural import LayoutOptions

__all__ = ["ConfigError", "EnvOptions", "NetworkConfig", "OnlineEncoderConfig", "PPOConfig", "RunConfig",
           "TrainConfig", "check_resume", "load_run_config", "preset", "validate"]


@dataclasses.dataclass(frozen=True)
class PPOConfig:
  """What PPO optimizes and how: the budget, the seeds, the batch and the loss."""

  total_steps: int = 2_000_000
  """Env steps to train for, per seed."""
  seed: int = 0
  """Seed of the first run; seed i of --num-seeds uses seed + i."""
  num_seeds: int = 1
  """Independent seeds trained in one program (how: --seed-loop)."""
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

  def validate(self) -> None:
    """ConfigError naming the field."""
    positive(self, "total_steps", "num_seeds", "num_envs", "rollout_length", "minibatch_size", "epochs")
    if self.batch_size % self.minibatch_size:
      raise ConfigError(
          f"minibatch-size {self.minibatch_size} does not divide the batch num-envs x rollout-length = "
          f"{self.num_envs} x {self.rollout_length} = {self.batch_size}")
    finite_number(self, "learning_rate", "entropy_coef", "vf_coef", "gamma", "gae_lambda", "clip_eps",
                  "max_grad_norm")
    positive(self, "learning_rate", "clip_eps", "max_grad_norm")
    at_least_zero(self, "entropy_coef", "vf_coef")
    for name in ("gamma", "gae_lambda"):
      if not 0 < getattr(self, name) <= 1:
        raise ConfigError(f"{name.replace('_', '-')} must lie in (0, 1], got {getattr(self, name)}")

  def whole_sequences(self, what: str) -> None:
    """ConfigError unless minibatches can be whole env sequences (`what` needs them)."""
    envs = self.minibatch_size // self.rollout_length
    if self.minibatch_size % self.rollout_length or envs == 0 or self.num_envs % envs:
      raise ConfigError(
          f"{what} trains on whole env sequences: minibatch-size {self.minibatch_size} must be a multiple of "
          f"rollout-length {self.rollout_length} whose quotient divides num-envs {self.num_envs}")


SEED_LOOPS = ("vmap", "map")


@dataclasses.dataclass(frozen=True)
class RunConfig:
  """Where and how the program runs, and what the run directory gets: devices, calls, checkpoints, tests."""

  devices: int = 1
  """Devices of this host (of all hosts, after jax.distributed.initialize) to spread the run over; 0: all of
  them. One device is a mesh of one (eden_jax.ppo.distribute)."""
  shard: str = "envs"
  """How the run is split over --devices: envs (each seed's envs split evenly, gradients averaged across
  devices; the same result as one device) or seeds (whole seeds per device)."""
  seed_loop: str = "vmap"
  """How one program computes its seeds: vmap (batched: every step computes all seeds at once; the image
  modality's convolutions become convolutions grouped over the seeds) or map (lax.map: the seeds one after the
  other inside the same compiled program, each at one seed's shapes; one seed is vmapped either way). The same
  numbers either way, up to float rounding; which is faster depends on the device and the modality (python -m
  eden_jax.bench train --seed-loop): the image modality takes map on the CPU and in the GPU's fast preset. map
  runs whole seeds in turn, so it does not go with --shard seeds over several devices."""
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

  @property
  def seeds_sharded(self) -> bool:
    """Seeds split over several devices (devices 0: all of them), which seed-loop map cannot serve: it computes
    the seeds one after the other."""
    return self.shard == "seeds" and self.devices != 1

  def validate(self) -> None:
    """ConfigError naming the field (the layout against the envs and seeds: `eden_jax.ppo.config.validate`)."""
    positive(self, "iterations_per_call", "checkpoint_every", "eval_episodes")
    if self.devices < 0:
      raise ConfigError(f"devices must be >= 0 (0: all), got {self.devices}")
    at_least_zero(self, "eval_every")
    one_of(self, "seed_loop", SEED_LOOPS)
    if self.seed_loop == "map" and self.seeds_sharded:
      raise ConfigError("seed-loop map computes the seeds one after the other, so shard seeds would leave all "
                        "devices but one idle at each turn: use seed-loop vmap with shard seeds, or shard envs")


ENCODER_FLAG_DOC = ("none: the policy reads the ground-truth grid code; online: it reads the grid-cell encoder's "
                    "prediction, and the encoder learns inside the same training iteration (grid modality only; "
                    "the --encoder-* options and --visual-extractor configure it).")
PRESETS = ("fast", "paper", "budget")


@dataclasses.dataclass(frozen=True)
class FlatField:
  """One name of the flat namespace (a flag without its dashes): which section's field it is, and its doc."""

  name: str
  section: str
  field: str
  type: typing.Any
  doc: str


@dataclasses.dataclass(frozen=True)
class TrainConfig:
  """Everything a training run depends on (saved as config.json in the run directory)."""

  preset: str = "fast"
  """Defaults to start from: paper (the paper's PPO numbers), fast (many envs) or budget (many PPO updates per
  sample, for budgets of a few million env steps such as the offices' 1 M)."""
  env: EnvOptions = EnvOptions()
  layout: LayoutOptions = LayoutOptions()
  network: NetworkConfig = NetworkConfig()
  ppo: PPOConfig = PPOConfig()
  run: RunConfig = RunConfig()
  online_encoder: OnlineEncoderConfig | None = None

  SECTIONS: typing.ClassVar[dict] = {"env": EnvOptions, "layout": LayoutOptions, "network": NetworkConfig,
                                      "ppo": PPOConfig,
                                      "run": RunConfig, "online_encoder": OnlineEncoderConfig}
  SECTION_TITLES: typing.ClassVar[dict] = {
      "": "preset and encoder mode", "env": "env (scene, observation, sensors, motion tier)",
      "layout": "layout (the floorplans of --scene procedural)",
      "network": "network (the policy)", "ppo": "ppo (budget, seeds, batch, loss)",
      "run": "run (devices, calls, checkpoints, evaluation, run directory)",
      "online_encoder": "online encoder (with --encoder online)"}

  # -- the flat namespace --------------------------------------------------------------------------------------

  @classmethod
  def flat_fields(cls) -> list[FlatField]:
    """Every flat name, in the order of --help: preset, the sections' fields, --encoder before its own."""
    from eden_jax.config_cli import field_docs

    out = [FlatField("preset", "", "preset", str, field_docs(cls)["preset"])]
    for section, klass in cls.SECTIONS.items():
      if section == "online_encoder":
        out.append(FlatField("encoder", "", "encoder", str, ENCODER_FLAG_DOC))
      docs, hints = field_docs(klass), typing.get_type_hints(klass)
      out += [FlatField(flat_name(klass, f.name), section, f.name, hints[f.name], docs.get(f.name, ""))
              for f in dataclasses.fields(klass)]
    return out

  @classmethod
  def from_flat(cls, **flat) -> "TrainConfig":
    """The tree of flat names (any subset; the rest default). ``encoder="online"`` makes the online encoder's
    section; its fields without it are a ConfigError, as are unknown names."""
    where = {f.name: f for f in cls.flat_fields()}
    no_unknown(flat, where, "the config", "; the fields are TrainConfig's (`python -m eden_jax.train --help` "
               "lists them as flags)")
    encoder = flat.pop("encoder", "none")
    if encoder not in ("none", "online"):
      raise ConfigError(f"unknown encoder mode {encoder!r}; choose none or online")
    parts: dict[str, dict] = {s: {} for s in cls.SECTIONS}
    for k, v in flat.items():
      f = where[k]
      if f.section:
        parts[f.section][f.field] = tuple(v) if isinstance(v, list) else v
    if encoder == "none" and parts["online_encoder"]:
      names = ", ".join(where_k.replace("_", "-") for where_k in flat if where[where_k].section == "online_encoder")
      raise ConfigError(f"{names} configure the online encoder: they apply with --encoder online only")
    sections = {s: klass(**parts[s]) for s, klass in cls.SECTIONS.items() if s != "online_encoder"}
    online = OnlineEncoderConfig(**parts["online_encoder"]) if encoder == "online" else None
    return cls(preset=flat.get("preset", cls.preset), online_encoder=online, **sections)

  def flat(self) -> dict:
    """{flat name: value} of every field (the online encoder's only when it is on), and ``encoder``."""
    out = {}
    for f in self.flat_fields():
      if not f.section:
        out[f.name] = self.encoder if f.name == "encoder" else self.preset
      elif getattr(self, f.section) is not None:
        out[f.name] = getattr(getattr(self, f.section), f.field)
    return out

  def override(self, **flat) -> "TrainConfig":
    """This config with the flat-named fields changed (``encoder="none"`` drops the online encoder)."""
    base = self.flat()
    if flat.get("encoder") == "none":
      sections = {f.name: f.section for f in self.flat_fields()}
      base = {k: v for k, v in base.items() if sections[k] != "online_encoder"}
    return TrainConfig.from_flat(**{**base, **flat})

  @property
  def encoder(self) -> str:
    """none | online: what the --encoder flag says."""
    return "none" if self.online_encoder is None else "online"

  # -- config.json ---------------------------------------------------------------------------------------------

  def to_json(self) -> str:
    return json.dumps(dataclasses.asdict(self), indent=1)

  @classmethod
  def from_json(cls, text: str) -> "TrainConfig":
    """The config of a config.json: the tree, or the flat form older runs wrote (migrated)."""
    raw = json.loads(text)
    if not isinstance(raw, dict):
      raise ConfigError("config.json does not hold an object")
    if not any(s in raw for s in cls.SECTIONS):
      return cls.from_flat(**_migrate_flat(raw))
    no_unknown(raw, {*cls.SECTIONS, "preset"}, "config.json")
    sections = {s: from_dict(klass, raw.get(s) or {}, f"config.json's {s}") for s, klass in cls.SECTIONS.items()
                if s != "online_encoder"}
    online = raw.get("online_encoder")
    online = None if online is None else from_dict(OnlineEncoderConfig, online, "config.json's online_encoder")
    return cls(preset=raw.get("preset", cls.preset), online_encoder=online, **sections)


# A position run's config.json written before position_encoding existed was trained on the heading reading (the
# only one then); the default became appendix since.
LEGACY_POSITION = {"position_encoding": "heading"}


def _migrate_flat(raw: dict) -> dict:
  """The flat config.json of a run written before the config tree, as flat names `from_flat` takes: the online
  encoder's fields (stored at their defaults in every run) go where the encoder was off."""
  names = {f.name: f for f in TrainConfig.flat_fields()}
  no_unknown(raw, names, "config.json")
  if raw.get("modality") == "position":
    raw = {**LEGACY_POSITION, **raw}
  if raw.get("encoder", "none") == "none":
    raw = {k: v for k, v in raw.items() if names[k].section != "online_encoder"}
  return raw


# Fields that may change when a run is resumed: they change how long or how
# often, never what is computed.
RESUMABLE_CHANGES = ("total_steps", "iterations_per_call", "checkpoint_every", "eval_every", "eval_episodes",
                     "devices", "shard", "seed_loop")  # the layout and seed loop change where and how, not what


# The high-fidelity tier's defaults, for scenes whose table says "tier": "gazebo" (the office scenes): the
# paper's Gazebo agent is moved by physics and every modality reads a sector-averaged LiDAR.
GAZEBO_TIER = dict(physics=True, lidar=True, lidar_rays_per_beam=8)
# ... and in the paper preset its recurrent PPO (and, with --encoder online, its encoder architecture).
GAZEBO_PAPER = dict(policy="recurrent", num_envs=6)  # the paper ran 6 Gazebo envs
GAZEBO_PAPER_ENCODER = dict(encoder_arch="gazebo")
# ... and in the paper preset the reading of the office step that reproduces the paper's office results better: one
# simulated second a step (the movement-scheme appendix: "approximately one simulated second within Gazebo"), the
# physics tier's Twist held over 20 MJX steps of 0.05 s (the training section's "step size of 0.05 sim_seconds",
# read as Gazebo's physics step; `bench control-period`: stable there, not at 0.1 s). At the paper's budget (1 M
# env steps, 5 seeds, the kinematic tier, NVIDIA H200) office_open reached 99.0 % at 1 s against 95.0 % at 0.05 s
# (95 % training success after a median 27.6 k env steps against 630 k), office_complex 29.7 % against 17.6 %:
# experiments/results/paper_budget_rows/NVIDIA_H200/office_*-grid-kinematic*.json. The fast and budget presets
# keep 0.05 s, at which their discounts were chosen and their full-budget results measured.
GAZEBO_PAPER_PERIOD = dict(control_period=1.0, physics_timestep=0.05)
# ... and in the fast preset a discount whose horizon spans the offices' paths: they are 100-400 control steps
# of 0.05 s, beyond gamma 0.99's ~100. At 100 M steps (H100, office_complex, grid, 1 seed, 1,000 episodes)
# 0.99 reached 35.7 % (0 % from starts 12 m or more away), 0.998 99.8 % (99 % of those):
# experiments/results/ppo_office_complex_grid_100M_*.
GAZEBO_FAST = dict(gamma=0.998)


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
  8 rays per beam; in the paper preset the recurrent policy, the gazebo encoder and one simulated second a step
  (physics timestep 0.05 s) unless --control-period is given; in the fast preset gamma 0.998); explicit overrides
  (e.g. --no-physics, --gamma 0.99, --control-period 0.05) still win."""
  tier = dict(GAZEBO_TIER) if scene_tier(overrides.get("scene", EnvOptions.scene)) == "gazebo" else {}
  if tier and name == "paper":
    tier.update(GAZEBO_PAPER)
    if overrides.get("encoder") == "online":
      tier.update(GAZEBO_PAPER_ENCODER)
  elif tier and name == "fast":
    tier.update(GAZEBO_FAST)
  merged = {**tier, **overrides}
  if tier and name == "paper" and "control_period" not in overrides:
    merged["control_period"] = GAZEBO_PAPER_PERIOD["control_period"]
    if merged.get("physics") and "physics_timestep" not in overrides:
      merged["physics_timestep"] = GAZEBO_PAPER_PERIOD["physics_timestep"]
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
  layout = RunConfig(shard=overrides.get("shard", RunConfig.shard), devices=overrides.get("devices", RunConfig.devices))
  if overrides.get("modality") == "image" and (platform == "cpu" or name == "fast") and not layout.seeds_sharded:
    # Seeds of the image modality in turn: vmapped, their convolutions become convolutions grouped over the
    # seeds. On the 2-core CPU 2 seeds x 64 envs trained at 245 env steps/s in turn against 102 vmapped (the
    # update 6x slower); on the H200 (fast preset) 5 seeds x 4,096 envs in open_room at 490 k against 126 k (one
    # seed alone: 480 k). experiments/results/bench_train_fast_open_room_image_x*_{cpu-2core,NVIDIA_H200}.json.
    # Unmeasured on a GPU for the small-batch presets (paper, budget: 10-16 envs, latency-bound there, where
    # seeds in turn would add up their latencies), which stay vmapped; so do seeds sharded over devices (a
    # lax.map cannot be split across them).
    base.update(seed_loop="map")
  base.update(overrides)
  return TrainConfig.from_flat(**base, preset=name)


def validate(cfg: TrainConfig) -> None:
  """Raises ConfigError naming the problem, before anything is built or compiled: each section's own rules, then
  those between sections."""
  from eden_jax.ppo.distribute import DistributeError, check_layout

  one_of(cfg, "preset", PRESETS)
  env, net, ppo, run, online = cfg.env, cfg.network, cfg.ppo, cfg.run, cfg.online_encoder
  env.validate()
  _validate_layout(cfg)
  net.validate(env.image_size if env.modality == "image" else None)
  ppo.validate()
  run.validate()
  try:
    check_layout(ppo.num_envs, ppo.num_seeds, run.devices or 1, run.shard)
  except DistributeError as e:
    raise ConfigError(str(e)) from None
  if env.modality != "image" and net.cnn_customized:
    raise ConfigError(f"cnn-dtype, cnn-space-to-depth and cnn-kernel-grad apply to the image modality only, not to "
                      f"{env.modality!r}")
  if net.policy == "recurrent":
    if env.modality == "image" or online is not None:
      raise ConfigError("the recurrent policy reads vector observations: not the image modality or --encoder online")
    ppo.whole_sequences("the recurrent policy")
  if online is None:
    return
  online.validate()
  if env.modality != "grid":
    raise ConfigError(f"encoder online predicts the grid code: it needs modality grid, not {env.modality!r}")
  explore = online.explore_envs
  if explore and (online.rl_grad or net.policy != "mlp" or run.devices != 1):
    raise ConfigError("encoder-explore-envs works with the separate encoder update, the mlp policy and one "
                      "device (not encoder-rl-grad, not the recurrent policy, not devices > 1 yet)")
  if not online.envs <= ppo.num_envs:
    raise ConfigError(f"encoder-envs must be between 0 and num-envs = {ppo.num_envs}, got {online.envs}")
  n = (online.envs or ppo.num_envs) + explore
  if n % online.minibatches:
    raise ConfigError(f"encoder-minibatches {online.minibatches} does not divide the {n} encoder envs"
                      + (f" ({n - explore} policy + {explore} explorer envs)" if explore else ""))
  if online.rl_grad:
    ppo.whole_sequences("encoder-rl-grad")


def _validate_layout(cfg: TrainConfig) -> None:
  """The layout section applies to scene procedural only; there it is validated with the env it draws for."""
  if not cfg.env.procedural:
    if cfg.layout != LayoutOptions():
      changed = [flat_name(LayoutOptions, f.name).replace("_", "-") for f in dataclasses.fields(LayoutOptions)
                 if getattr(cfg.layout, f.name) != getattr(LayoutOptions, f.name)]
      raise ConfigError(f"{', '.join(changed)} apply to --scene procedural only, not to {cfg.env.scene!r}")
    return
  from eden_jax.envs.procedural_env import ProceduralConfig, check_robot_fits

  ProceduralConfig(layout=cfg.layout, modality=cfg.env.modality, progress_reward=cfg.env.progress_reward).validate()
  if cfg.env.physics:
    from eden_jax.envs.physics import RobotConfig

    check_robot_fits(cfg.layout, RobotConfig())
  if cfg.online_encoder is not None and cfg.online_encoder.input != "landmarks":
    raise ConfigError(f"encoder-input {cfg.online_encoder.input!r} reads the camera's image features, which the "
                      f"procedural env does not compute: the encoder reads the layouts' tags (encoder-input landmarks)")


def check_resume(stored: TrainConfig, requested: dict) -> TrainConfig:
  """The stored config with the allowed changes (flat names: `RESUMABLE_CHANGES`, and run_dir) applied;
  ConfigError for any other change."""
  have = stored.flat()
  no_unknown(requested, {f.name for f in TrainConfig.flat_fields()}, "the resumed config")
  bad = {k: (have.get(k), v) for k, v in requested.items()
         if k not in RESUMABLE_CHANGES and k != "run_dir" and have.get(k) != v}
  steps = stored.ppo.total_steps
  if stored.online_encoder is not None and requested.get("total_steps", steps) != steps:
    raise ConfigError(f"cannot change total-steps ({steps} -> {requested['total_steps']}) when "
                      "resuming an encoder-online run: its ground-truth-to-prediction schedule is a fraction "
                      "of total-steps")
  if stored.ppo.anneal_lr and requested.get("total_steps", steps) != steps:
    raise ConfigError(f"cannot change total-steps ({steps} -> {requested['total_steps']}) when "
                      "resuming an anneal-lr run: its step sizes decay to 0 at total-steps")
  if bad:
    desc = ", ".join(f"{k.replace('_', '-')}: run has {a!r}, asked {b!r}" for k, (a, b) in bad.items())
    raise ConfigError(f"cannot resume with a different config ({desc}); only "
                      f"{', '.join(x.replace('_', '-') for x in RESUMABLE_CHANGES)} may change")
  return stored.override(**{k: v for k, v in requested.items() if k in RESUMABLE_CHANGES})


def _checkpointed_config(run_dir: Path) -> tuple[TrainConfig, Path] | None:
  """The config the newest readable checkpoint holds a copy of (`checkpoint.save` writes one beside each state, as
  orbax JSON: checkpoints/STEP/config/metadata), and its path; None when there is none."""
  folder = run_dir / "checkpoints"
  steps = sorted((int(d.name) for d in folder.iterdir() if d.name.isdigit()), reverse=True) if folder.is_dir() else []
  for step in steps:
    path = folder / str(step) / "config" / "metadata"
    try:
      return TrainConfig.from_json(path.read_text()), path
    except (OSError, ValueError, TypeError, KeyError, AttributeError):  # ConfigError included
      continue
  return None


def load_run_config(run_dir: Path) -> TrainConfig:
  """The config of the run in `run_dir`: its config.json or, where that is missing or damaged (truncated,
  overwritten) and a checkpoint holds a copy, the newest copy, with a warning (nothing is written: a resume
  writes config.json anew). ConfigError when there is neither."""
  import sys

  run_dir = Path(run_dir)
  path = run_dir / "config.json"
  if not path.is_file():
    problem = None
  else:
    try:
      return TrainConfig.from_json(path.read_text())
    except ConfigError as e:  # a readable JSON object that is no config (an unknown field, a bad value)
      problem = f"{path}: {e}"
    except (ValueError, TypeError, KeyError, AttributeError) as e:  # truncated or overwritten: not UTF-8, not JSON
      problem = f"{path} is unreadable, truncated or overwritten ({type(e).__name__}: {e})"
  copy = _checkpointed_config(run_dir)
  if copy is None:
    if problem is None:
      raise ConfigError(f"{run_dir} is not a run directory: no config.json there (and no checkpoint with a copy)")
    raise ConfigError(f"{problem}; no checkpoint holds a readable copy of it") from None
  cfg, where = copy
  print(f"warning: {problem or f'{path} is missing'}; using the copy in {where}", file=sys.stderr)
  return cfg
