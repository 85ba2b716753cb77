"""XLA options against a baseline for one bench command, alternated round by round: a JSON record of every run.

    python tools/xla_flags_rounds.py --rounds 2 --set base= --set autotune0=--xla_gpu_autotune_level=0 \\
        --bench "train --preset fast --scene complex_room --modality grid --repeats 3" --out X.json

Each run is `XLA_FLAGS=<the set's flags> python -m eden_jax.bench <--bench> --out <a temporary file>` in a new
process with jax's persistent compilation cache off (every program compiled, as a cold start is), the sets in
turn within each round, so that the machine's drift falls on all of them alike. The record keeps every run's
bench record beside its set, round and flags, and per set the range of compile seconds and of env steps/s.
XLA reads its flags once per process, hence one process a run. The record is written again after every run, so
a call cut short (a time limit's SIGTERM) keeps the runs that finished.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path


def parse_set(text: str) -> tuple[str, str]:
  name, sep, flags = text.partition("=")
  if not sep or not name:
    raise argparse.ArgumentTypeError(f"--set wants NAME=FLAGS (FLAGS may be empty), not {text!r}")
  return name, flags


def summary(runs: list[dict]) -> dict:
  """Per set: the range (min, max) of its runs' compile seconds and env steps/s, where the records have them."""
  out = {}
  for name in dict.fromkeys(r["set"] for r in runs):
    mine = [r for r in runs if r["set"] == name]
    out[name] = {"xla_flags": mine[0]["xla_flags"], "runs": len(mine)}
    for field in ("compile_s", "env_steps_per_s"):
      vals = [r["record"][field] for r in mine if isinstance(r["record"].get(field), (int, float))]
      if vals:
        out[name][field] = [min(vals), max(vals)]
    secs = [r["record"]["seconds"]["total"] for r in mine if isinstance(r["record"].get("seconds"), dict)]
    if secs:  # bench solve: the cold time from the process's start
      out[name]["total_s"] = [min(secs), max(secs)]
  return out


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--set", dest="sets", type=parse_set, action="append", required=True,
                 help="NAME=FLAGS, repeated; the first is the baseline (an empty FLAGS: XLA's defaults)")
  p.add_argument("--bench", required=True, help="the arguments of python -m eden_jax.bench, as one string")
  p.add_argument("--rounds", type=int, default=2)
  p.add_argument("--timeout", type=float, default=300, help="seconds a run may take")
  p.add_argument("--out", type=Path, required=True)
  args = p.parse_args(argv)
  if args.rounds < 1 or len({n for n, _ in args.sets}) != len(args.sets):
    p.error("--rounds must be positive and every --set name distinct")
  bench_args = shlex.split(args.bench)
  if "--out" in bench_args:
    p.error("--bench must not name --out: each run writes its own record")
  env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_COMPILATION_CACHE_DIR")}
  env["JAX_ENABLE_COMPILATION_CACHE"] = "false"
  runs = []
  with tempfile.TemporaryDirectory() as tmp:
    for rnd in range(1, args.rounds + 1):
      for name, flags in args.sets:
        out = Path(tmp) / f"{name}_{rnd}.json"
        cmd = [sys.executable, "-m", "eden_jax.bench", *bench_args, "--out", str(out)]
        try:
          proc = subprocess.run(cmd, env={**env, "XLA_FLAGS": flags}, capture_output=True, text=True,
                                timeout=args.timeout, check=False)
        except subprocess.TimeoutExpired:
          print(f"round {rnd} {name}: over {args.timeout:.0f} s, left out", flush=True)
          continue
        if proc.returncode != 0 or not out.is_file():
          print(f"round {rnd} {name}: exit {proc.returncode}\n{proc.stderr[-1500:]}", file=sys.stderr, flush=True)
          continue
        rec = json.loads(out.read_text())
        if not isinstance(rec, dict):
          print(f"python -m eden_jax.bench {args.bench} writes a list of records; this tool compares benches that "
                "write one (train, solve)", file=sys.stderr)
          return 2
        runs.append({"set": name, "round": rnd, "xla_flags": flags, "record": rec})
        print(f"round {rnd} {name}: " + ", ".join(f"{k} {rec[k]:,.1f}" for k in ("compile_s", "env_steps_per_s")
                                                  if isinstance(rec.get(k), (int, float))), flush=True)
        write(args, runs)
  if not runs:
    print("no run finished", file=sys.stderr)
    return 1
  print(f"wrote {args.out}")
  return 0 if len(runs) == args.rounds * len(args.sets) else 1


def write(args: argparse.Namespace, runs: list[dict]) -> None:
  """The record of the runs so far (`planned` says how many the call meant to make), replaced atomically."""
  first = runs[0]["record"]
  record = {"what": f"XLA_FLAGS sets alternated over {args.rounds} round(s), one new process a run, jax's "
                    f"persistent compilation cache off: python -m eden_jax.bench {args.bench}",
            "device": first.get("device"), "platform": first.get("platform"), "cpu_count": first.get("cpu_count"),
            "cpu_model": first.get("cpu_model"), "planned_runs": args.rounds * len(args.sets),
            "summary": summary(runs), "runs": runs}
  args.out.parent.mkdir(parents=True, exist_ok=True)
  tmp = args.out.with_name(args.out.name + ".tmp")
  tmp.write_text(json.dumps(record, indent=1) + "\n")
  tmp.replace(args.out)


if __name__ == "__main__":
  sys.exit(main())
