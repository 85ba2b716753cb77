"""Train EDEN policies with PPO: ``python -m eden_jax.train [options]``.

With no options: the `fast` preset sized for this machine, open_room, the
ground-truth grid code; on 2 CPU cores that is about a minute of training
followed by a 1,000-episode evaluation. Every option is a field of a
section of `eden_jax.ppo.config.TrainConfig` (grouped below by section);
`--preset` picks the defaults the other options override. A shell over
`eden_jax.train(eden_jax.preset(...))`. The run directory gets config.json, metrics.jsonl,
TensorBoard events (tb/), orbax checkpoints (checkpoints/), devices.jsonl
(the card each training segment ran on), eval.json and eval_trajectories.png.
`--resume RUN_DIR` continues a run from its last checkpoint (only the length
and logging cadence may change). Compiled programs are kept in jax's persistent
compilation cache (`--compile-cache`, default ~/.cache/eden_jax/xla;
`--no-compile-cache` turns it off): the same run again starts without compiling.

Exit codes: 0 done, 2 bad options (nothing was compiled), 3 a non-finite loss
(the last good checkpoint is kept), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys

from eden_jax import api, config_cli
from eden_jax.encoder.store import EncoderCheckpointError
from eden_jax.ppo.config import ConfigError, TrainConfig
from eden_jax.ppo.distribute import DistributeError
# Importable from here as before the API existed (scripts and notebooks use them): the env a config describes,
# its trainer, the run directory's files.
from eden_jax.ppo.build import build_trainer, env_options  # noqa: F401
from eden_jax.runs import CONFIG_FILE, MetricsLog, note_devices, training_devices  # noqa: F401


def parse_config(argv: list[str] | None) -> tuple[TrainConfig, bool]:
  """(config, resuming) from the command line; ConfigError for anything that cannot run."""
  p = argparse.ArgumentParser(prog="python -m eden_jax.train", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue the run in RUN_DIR")
  config_cli.add_fields(p, TrainConfig)
  config_cli.add_compile_cache(p)
  args = p.parse_args(argv)
  config_cli.use_compile_cache(args)
  given = config_cli.given(args, TrainConfig)
  if args.resume:
    return api.resume_config(args.resume, **given), True
  return api.preset(given.pop("preset", "fast"), **given), False  # api.train names an empty run-dir


def train(cfg: TrainConfig, resuming: bool) -> int:
  """`eden_jax.train` with a progress bar and the evaluation's summary; the exit code."""
  from tqdm import tqdm

  bar = None

  def start(text: str) -> None:
    nonlocal bar
    print(text, flush=True)
    # disable=None: a bar on a terminal, none in logs.
    bar = tqdm(total=cfg.ppo.total_iterations * cfg.ppo.batch_size, unit="step", unit_scale=True, dynamic_ncols=True,
               disable=None, desc="train", file=sys.stdout)

  def progress(step: int, row: dict) -> None:
    bar.update(step - bar.n)
    if row["train/success_rate"] is not None:
      bar.set_postfix(sps=f"{row['perf/sps']:.3g}", ret=f"{row['train/episode_return']:+.2f}",
                      success=f"{row['train/success_rate']:.2f}")

  try:
    result = api.train(cfg, progress_fn=progress, start_fn=start, resume=resuming)
  except (ConfigError, EncoderCheckpointError, DistributeError, api.NonFiniteLoss, api.TrainingStopped) as e:
    if bar is not None:
      bar.close()
    if isinstance(e, api.TrainingStopped):
      print(f"\n{e}" if str(e).startswith("interrupted") else str(e), file=sys.stderr)
      return 130
    print(f"error: {e}", file=sys.stderr)
    return 3 if isinstance(e, api.NonFiniteLoss) else 2
  bar.close()
  print(api.evaluation.format_summary(result.eval))
  print(f"wrote {result.run_dir}/eval.json, eval_trajectories.png, metrics.jsonl, checkpoints/")
  return 0


def main(argv: list[str] | None = None) -> int:
  try:
    cfg, resuming = parse_config(argv)
  except ConfigError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  return train(cfg, resuming)


api.callable_module(__name__, api.train)  # eden_jax.train(...) is the API's train

if __name__ == "__main__":
  sys.exit(main())
