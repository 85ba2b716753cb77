"""A run directory, and `load_run`: the one way the tools open a finished or interrupted training run.

A run directory holds config.json (the `TrainConfig`), metrics.jsonl, devices.jsonl (the card each stretch of
training ran on), checkpoints/ (orbax: the whole training state of every seed) and, once evaluated, eval.json.
`load_run(run_dir)` reads the config, builds the trainer (its env, networks and optimizer), restores the last
checkpoint into a template of shapes (nothing is initialized or compiled for it) and hands back a `Run`, whose
`policy(seed)` is the deterministic policy of one seed as a jitted function of one observation.

    run = eden_jax.load_run("runs/complex_room-grid-20261223-101010")
    act = run.policy()                        # seed 0's policy
    state = run.env.reset(jax.random.PRNGKey(0))
    action = act(state.obs)                   # [2]: linear and angular acceleration in [-1, 1]
    # a recurrent policy: action, carry = act(state.obs, carry), from carry = run.initial_carry()
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from pathlib import Path

import jax

from eden_jax.atomic_write import write_atomic
from eden_jax.machine import cpu_model
from eden_jax.ppo.config import ConfigError, TrainConfig, load_run_config


CONFIG_FILE, METRICS_FILE, DEVICES_FILE = "config.json", "metrics.jsonl", "devices.jsonl"


def note_devices(run_dir: Path, cfg: TrainConfig, from_step: int) -> None:
  """Append where the training goes on from `from_step` (a run resumed on another machine gets a second line), so
  that a result evaluated elsewhere can still name the card it was trained on."""
  row = {"from_step": from_step, "device": jax.devices()[0].device_kind, "platform": jax.default_backend(),
         "devices": cfg.run.devices or jax.device_count()}
  if row["platform"] == "cpu":
    row["cpu_count"] = os.cpu_count()
    row["cpu_model"] = cpu_model()
  with open(run_dir / DEVICES_FILE, "a") as f:
    f.write(json.dumps(row) + "\n")


def training_devices(run_dir: Path) -> list[dict]:
  """The lines `note_devices` wrote into the run (empty for a run trained before they were written)."""
  return read_log_if_any(Path(run_dir) / DEVICES_FILE)


def read_log(path: Path) -> list[dict]:
  """The rows of the JSON-lines log `path`. A torn last line (a process killed mid-write leaves one: no newline
  at its end, or not JSON) is dropped with a warning on stderr; an unreadable line before it is a RunError that
  names the file and the line."""
  import sys

  text = Path(path).read_text(errors="replace")
  lines = text.split("\n")
  last_i = max((i for i, l in enumerate(lines) if l.strip()), default=-1)
  rows = []
  for i, line in enumerate(lines):
    if not line.strip():
      continue
    last = i == last_i
    try:
      row = json.loads(line)
      if not isinstance(row, dict):
        raise ValueError("not a JSON object")
      if last and not text.endswith("\n"):
        raise ValueError("no newline at its end")
    except ValueError as e:
      if last:
        print(f"warning: {path}: dropping its torn last line {i + 1} ({e}), as a process stopped mid-write "
              f"leaves it", file=sys.stderr)
        break
      raise RunError(f"{path}: line {i + 1} is not a JSON object ({e}); the log is damaged (repair or remove that "
                     f"line to go on)") from None
    rows.append(row)
  return rows


def read_log_if_any(path: Path) -> list[dict]:
  """`read_log` of `path`, or no rows where there is no such file."""
  return read_log(path) if Path(path).is_file() else []


def truncate_log(path: Path, step: int, key: str = "step", rows: list[dict] | None = None) -> list[dict]:
  """Drop the lines of the JSON-lines log `path` whose `key` is past `step` (a resume from the checkpoint at `step`
  redoes them) and a torn last line; the lines kept. `rows`: the log as `read_log` already read it (read here
  otherwise). The file is replaced whole (written beside it, then renamed), so that a crash here leaves it as it
  was."""
  if not path.exists():
    return []
  keep = [r for r in (read_log(path) if rows is None else rows) if r.get(key, 0) <= step]
  write_atomic(path, "".join(json.dumps(r) + "\n" for r in keep))
  return keep


class MetricsLog:
  """metrics.jsonl (one JSON object per log point) and TensorBoard scalars."""

  def __init__(self, run_dir: Path, resume_step: int | None):
    self.path = run_dir / METRICS_FILE
    if resume_step is not None:  # log points written after the checkpoint we resume from will be redone
      truncate_log(self.path, resume_step)
    from tensorboardX import SummaryWriter

    self.tb = SummaryWriter(str(run_dir / "tb"))

  def write(self, step: int, values: dict) -> None:
    with self.path.open("a") as f:
      f.write(json.dumps({"step": step, **values}) + "\n")
    for k, v in values.items():
      if isinstance(v, (int, float)):
        self.tb.add_scalar(k, v, step)
    self.tb.flush()


class RunError(ConfigError):
  """A run directory that cannot be opened (no config.json, no checkpoint, or a seed it does not have)."""


class RunInUse(RunError):
  """Another process is training in this run directory."""


LOCK_FILE = "train.lock"


@contextlib.contextmanager
def run_lock(run_dir: Path):
  """Holds `run_dir`'s writer lock while training: a second `train` there raises RunInUse, naming the holder.

  An advisory `fcntl.flock` on `run_dir/train.lock`, which the kernel releases when its process ends however it
  ends: a lock file left by a killed process holds no lock, so it is stale by construction and the next writer
  takes it over (and says so). The file keeps the holder's pid, host and start time, for the message. Not a
  lock across hosts on filesystems without flock (some network mounts)."""
  import fcntl
  import socket
  import sys
  import time

  run_dir.mkdir(parents=True, exist_ok=True)
  path = run_dir / LOCK_FILE
  fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
  try:
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
  except OSError:
    holder = os.pread(fd, 1024, 0).decode(errors="replace").strip() or "another process"
    os.close(fd)
    raise RunInUse(f"{run_dir} is in use by {holder}: one writer per run directory (wait for it to end, or train "
                   f"into another --run-dir)") from None
  try:
    left = os.pread(fd, 1024, 0).decode(errors="replace").strip()
    if left:
      print(f"note: {path} was left by {left}, which no longer holds it; taking it over", file=sys.stderr)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}"
              .encode(), 0)
    yield path
  finally:
    os.ftruncate(fd, 0)  # an empty file: released cleanly (a killed holder leaves its line, read as stale above)
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


@dataclasses.dataclass(frozen=True, eq=False)
class Run:
  """A restored run: its folder, config, trainer (`trainer.env` is its env), the env steps a seed its checkpoint
  has trained, and the stacked training state (leading axis: the seeds `cfg.ppo.seeds`)."""

  run_dir: Path
  cfg: TrainConfig
  trainer: object
  step: int
  state: object

  @property
  def env(self):
    """The run's env (auto-resetting, unbatched: vmap it)."""
    return self.trainer.env

  def seed_params(self, seed_index: int = 0) -> tuple:
    """(policy params, observation normalizer) of the run's seed number `seed_index` (0 = its first)."""
    if not 0 <= seed_index < self.cfg.ppo.num_seeds:
      raise RunError(f"{self.run_dir} trained {self.cfg.ppo.num_seeds} seed(s), numbered 0 to "
                     f"{self.cfg.ppo.num_seeds - 1}; not {seed_index}")
    pick = lambda tree: jax.tree.map(lambda x: x[seed_index], tree)
    return pick(self.state.params), pick(self.state.normalizer)

  def initial_carry(self):
    """The recurrent policy's LSTM carry at an episode's start, for one env (None for a policy without one)."""
    carry = self.trainer.initial_policy_carry(1)
    return None if carry is None else jax.tree.map(lambda x: x[0], carry)

  def policy(self, seed_index: int = 0, deterministic: bool = True):
    """A jitted `(obs, key=None) -> action` for one env's observation: the mode of the seed's policy (or a
    sample, with `deterministic=False` and a key); batch it with `jax.vmap`. The recurrent policy carries its
    LSTM state: `(obs, carry, key=None) -> (action, carry)`, starting each episode from `initial_carry()`.
    An online-encoder run's policy reads the encoder's code, which `eden_jax.evaluate` steps beside it."""
    params, normalizer = self.seed_params(seed_index)
    trainer = self.trainer
    one = lambda tree: jax.tree.map(lambda x: x[None], tree)
    first = lambda tree: jax.tree.map(lambda x: x[0], tree)
    start = jax.numpy.zeros((1,))  # the carry given is the episode's: `initial_carry()` at its start

    def key_or_default(key):
      return jax.random.PRNGKey(0) if key is None else key

    if trainer.recurrent:
      @jax.jit
      def act_recurrent(obs, carry, key=None):
        carry, action = trainer.act(params, normalizer, one(carry), one(obs), start, key_or_default(key),
                                    deterministic)
        return action[0], first(carry)

      return act_recurrent

    @jax.jit
    def act(obs, key=None):
      return trainer.policy(params, normalizer, one(obs), key_or_default(key), deterministic=deterministic)[0]

    return act


def load_run(run_dir: str | Path, *, encoder_sensors: bool = False) -> Run:
  """The run in `run_dir`, restored from its last checkpoint.

  `encoder_sensors`: the env also reads the grid-cell encoder's sensors (to drive a ground-truth policy with
  an encoder in front of it).

  A damaged newest checkpoint gives way to the one before it, with a warning (`checkpoint.restore`); nothing in
  the folder is changed. Raises RunError (a ConfigError) for a folder without config.json, with an unreadable
  one, or without a checkpoint that restores; EncoderCheckpointError for an online run whose encoder-init does
  not fit.
  """
  from eden_jax.ppo import checkpoint
  from eden_jax.ppo.build import build_trainer

  run_dir = Path(run_dir)
  try:
    cfg = load_run_config(run_dir)
  except ConfigError as e:
    raise RunError(str(e)) from None
  trainer = build_trainer(cfg)
  if not (run_dir / "checkpoints").is_dir():  # (the manager would create it: a read leaves the folder as it was)
    raise RunError(f"{run_dir} has no checkpoint (no checkpoints/ folder)")
  try:
    step, state = checkpoint.restore(checkpoint.manager(run_dir), trainer.abstract_seeds(cfg.ppo.seeds))
  except checkpoint.CheckpointDamaged as e:
    raise RunError(f"{run_dir}: {e}") from None
  if state is None:
    raise RunError(f"{run_dir} has no checkpoint (checkpoints/ is empty)")
  if encoder_sensors:
    # The checkpoint's env states hold the run's own sensors, so it restores into the run's trainer; the one
    # handed back reads the encoder's sensors too (its policy's params and normalizer are the same).
    trainer = build_trainer(cfg, encoder_sensors=True)
  return Run(run_dir=run_dir, cfg=cfg, trainer=trainer, step=int(step), state=state)
