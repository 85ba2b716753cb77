"""Evaluate a run: ``python -m eden_jax.evaluate RUN_DIR [--episodes N] [--stochastic] [--name NAME] [--seed S]``.

A shell over `eden_jax.evaluate(eden_jax.load_run(RUN_DIR), ...)`: 1,000 test episodes by default (the run's
eval-episodes), one per env, each from a fresh random start, with the deterministic policy unless
`--stochastic`; writes NAME.json (default eval.json) and NAME_trajectories.png into RUN_DIR. The record and its
statistics are described in `eden_jax.evaluation`. With no `--seed` the starts are the run's own, so that a
finished run's eval.json is recomputed episode for episode.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from eden_jax import api, config_cli
from eden_jax.encoder.store import EncoderCheckpointError
# The evaluation library, importable from here as before the API existed (scripts and tests use these names).
from eden_jax.evaluation import (SHORTEST_PATH_BANDS_M, _wilson, eval_key, eval_record, evaluate_seeds,  # noqa: F401
                                 format_summary, make_episode_runner, normalized_steps, readings, save_eval, spl,
                                 success_by_shortest_path, summarize, write_eval)


def main(argv: list[str] | None = None) -> int:
  p = argparse.ArgumentParser(prog="python -m eden_jax.evaluate", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("run_dir", type=Path)
  p.add_argument("--episodes", type=int, default=None, help="test episodes (default: the run's eval-episodes)")
  p.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean")
  p.add_argument("--name", default="eval",
                 help="writes NAME.json and NAME_trajectories.png into RUN_DIR (default eval, the end of training's "
                      "own; e.g. eval_stochastic keeps it beside a second evaluation)")
  p.add_argument("--seed", type=int, default=None,
                 help="seed of the evaluation starts (default: the run's own, which recomputes the eval.json "
                      "that the end of training wrote)")
  config_cli.add_compile_cache(p)
  args = p.parse_args(argv)
  config_cli.use_compile_cache(args)
  try:  # the API checks --episodes and --name
    record = api.evaluate(api.load_run(args.run_dir), episodes=args.episodes, seed=args.seed,
                          stochastic=args.stochastic, name=args.name)
  except (api.ConfigError, EncoderCheckpointError) as e:  # RunError included
    print(f"error: {e}", file=sys.stderr)
    return 2
  print(format_summary(record))
  print(f"wrote {args.run_dir / (args.name + '.json')} and {args.run_dir / (args.name + '_trajectories.png')}")
  return 0


api.callable_module(__name__, api.evaluate)  # eden_jax.evaluate(...) is the API's evaluate

if __name__ == "__main__":
  sys.exit(main())
