"""The paper's sequential encoder pipeline: ``python -m eden_jax.encoder collect|train|evaluate|analyze``, a shell
over `eden_jax.encoder_pipeline` (collect_dataset, train_encoder, evaluate_dropin, analyze_encoder).

1. ``collect``: windows of encoder inputs (landmark features + velocity) and
   ground-truth targets (grid code + heading) from a random agent and, with
   ``--policy RUN_DIR``, from a trained policy (half each). Default size: the
   paper's 20,000 windows x 400 steps on a GPU, 512 x 400 on a CPU.
2. ``train``: the encoder by MSE on sub-sequences of varying length, the carry
   starting from the paper's h0 (`eden_jax.encoder.supervised`); writes an
   encoder folder (encoder.json + params.npz), metrics.jsonl and checkpoints
   (``--resume`` continues from the last one).
3. ``evaluate``: a policy trained on the ground-truth code, fed the encoder's
   prediction instead (drop-in), over 1,000 episodes; the same starts with the
   ground truth beside it.
4. ``analyze``: heatmaps, gridness, position decoding and darkness
   (`eden_jax.analysis.encoder_report`) on fresh random-agent episodes.

Exit codes: 0 done, 2 bad input (a message names the file or option), 3 a non-finite loss, 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys


from eden_jax import encoder_pipeline as pipeline
from eden_jax.api import NonFiniteLoss, TrainingStopped
from eden_jax.encoder.dataset import DatasetError
from eden_jax.encoder.store import EncoderCheckpointError


def cmd_collect(args) -> None:
  pipeline.collect_dataset(args.scene, args.out, windows=args.windows, length=args.length, max_steps=args.max_steps,
                           policy=args.policy or None, batch=args.batch, seed=args.seed)


def cmd_train(args) -> None:
  pipeline.train_encoder(args.dataset, args.out, scene=args.scene, arch=args.arch, steps=args.steps, batch=args.batch,
                         min_length=args.min_length, max_length=args.max_length, learning_rate=args.learning_rate,
                         steps_per_call=args.steps_per_call, val_fraction=args.val_fraction, darkness=args.darkness,
                         seed=args.seed, resume=args.resume, max_minutes=args.max_minutes)


def cmd_evaluate(args) -> None:
  pipeline.evaluate_dropin(args.run, args.encoder, episodes=args.episodes, seed=args.seed, out=args.out or None)


def cmd_analyze(args) -> None:
  pipeline.analyze_encoder(args.encoder, scene=args.scene, windows=args.windows, length=args.length,
                           darkness_after=args.darkness_after, seed=args.seed, out=args.out or None)


def _collect_options(c, required: bool = True) -> None:
  c.add_argument("--scene", default="complex_room")
  c.add_argument("--out", required=required, help="dataset file (.npz)")
  c.add_argument("--windows", type=int, default=0, help="windows (0: 20,000 on a GPU, 512 on a CPU)")
  c.add_argument("--length", type=int, default=0, help="steps per window (0: max-steps)")
  c.add_argument("--max-steps", type=int, default=0,
                 help="episode length before truncation (0: the scene's: 400 in MiniWorld, 1,000 in the offices)")
  c.add_argument("--policy", default="", help="run directory of a trained policy (half the windows)")
  c.add_argument("--batch", type=int, default=0, help="envs stepped side by side (0: 2,048 on a GPU, 256 on a CPU)")
  c.add_argument("--seed", type=int, default=0)


def _train_options(t, required: bool = True) -> None:
  t.add_argument("--dataset", required=required)
  t.add_argument("--scene", default="complex_room")
  t.add_argument("--out", required=required, help="encoder folder")
  t.add_argument("--arch", default="miniworld", help="miniworld | gazebo")
  t.add_argument("--steps", type=int, default=0, help="gradient steps (0: 20,000 on a GPU, 300 on a CPU)")
  t.add_argument("--batch", type=int, default=0, help="sub-sequences per step (0: 256 on a GPU, 32 on a CPU)")
  t.add_argument("--min-length", type=int, default=20)
  t.add_argument("--max-length", type=int, default=0, help="0: the window length")
  t.add_argument("--learning-rate", type=float, default=1e-3)
  t.add_argument("--steps-per-call", type=int, default=50)
  t.add_argument("--val-fraction", type=float, default=0.1)
  t.add_argument("--darkness", type=float, default=0.0,
                 help="fraction of sub-sequences trained with landmarks zeroed from a random step on")
  t.add_argument("--seed", type=int, default=0)
  t.add_argument("--resume", action="store_true", help="continue the training in --out")
  t.add_argument("--max-minutes", type=float, default=0.0,
                 help="stop (and write the encoder) after this much training time; --resume continues")


def _evaluate_options(e, required: bool = True) -> None:
  e.add_argument("--run", required=required, help="run directory of a policy trained on the ground-truth grid code")
  e.add_argument("--encoder", required=required, help="encoder folder")
  e.add_argument("--episodes", type=int, default=1000)
  e.add_argument("--seed", type=int, default=12345)
  e.add_argument("--out", default="", help="folder for dropin_eval.json (default: the encoder folder)")


def _analyze_options(a, required: bool = True) -> None:
  a.add_argument("--encoder", required=required)
  a.add_argument("--scene", default="", help="default: the encoder's")
  a.add_argument("--windows", type=int, default=0, help="random-agent episodes (0: 2,000 on a GPU, 128 on a CPU)")
  a.add_argument("--length", type=int, default=400)
  a.add_argument("--darkness-after", type=int, default=100)
  a.add_argument("--seed", type=int, default=777)
  a.add_argument("--out", default="", help="default: ENCODER/analysis")


_OPTIONS = {"collect": _collect_options, "train": _train_options, "evaluate": _evaluate_options,
            "analyze": _analyze_options}


def parser() -> argparse.ArgumentParser:
  p = argparse.ArgumentParser(prog="python -m eden_jax.encoder", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  sub = p.add_subparsers(dest="command", required=True)
  helps = {"collect": "record encoder datasets", "train": "train an encoder on a dataset",
           "evaluate": "a ground-truth policy fed the encoder's prediction",
           "analyze": "heatmaps, gridness, decoding, darkness"}
  for name, add in _OPTIONS.items():
    add(sub.add_parser(name, help=helps[name]))
  return p


def kwargs_of(command: str, flags: list[str]) -> dict:
  """The keyword arguments of the pipeline function behind `command` that its CLI flags give (an experiment
  script's pass-through options, e.g. ``kwargs_of("train", ["--steps", "40"])`` -> ``{"steps": 40}``); a bad
  flag exits as argparse does."""
  p = argparse.ArgumentParser(prog=f"python -m eden_jax.encoder {command}")
  _OPTIONS[command](p, required=False)
  unset = object()
  p.set_defaults(**{dest: unset for dest in vars(p.parse_args([]))})
  return {k: v for k, v in vars(p.parse_args(flags)).items() if v is not unset}  # only the flags given


def main(argv: list[str] | None = None) -> int:
  from eden_jax.ppo.config import ConfigError
  from eden_jax.scenes import SceneError

  args = parser().parse_args(argv)
  cmd = {"collect": cmd_collect, "train": cmd_train, "evaluate": cmd_evaluate, "analyze": cmd_analyze}
  try:
    cmd[args.command](args)
  except (DatasetError, EncoderCheckpointError, ConfigError, SceneError) as e:  # PipelineError included
    print(f"error: {e}", file=sys.stderr)
    return 2
  except NonFiniteLoss as e:
    print(f"error: {e}", file=sys.stderr)
    return 3
  except TrainingStopped as e:
    print(f"\n{e}", file=sys.stderr)
    return 130
  return 0


if __name__ == "__main__":
  sys.exit(main())
