"""Bench train on two checkouts of the repository, alternating, and write one record of both:

    python tools/bench_commits.py BEFORE_DIR AFTER_DIR OUT.json [--rounds 5] [-- bench train options]

Each round runs ``python -m eden_jax.bench train`` (default options: ``--preset fast --scene complex_room
--modality grid --repeats 3``) in BEFORE_DIR, then in AFTER_DIR, with this interpreter, so that a drift of the
machine's speed falls on both alike; the record keeps every run's median env steps/s and compile time, each
checkout's commit and the median over rounds. For "the same speed before and after a change" checks.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

DEFAULT = ["--preset", "fast", "--scene", "complex_room", "--modality", "grid", "--repeats", "3"]


def bench_once(checkout: Path, options: list[str]) -> dict:
  with tempfile.TemporaryDirectory() as tmp:
    out = Path(tmp) / "bench.json"
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    subprocess.run([sys.executable, "-m", "eden_jax.bench", "train", *options, "--out", str(out)], cwd=checkout,
                   env=env, check=True, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("before", type=Path)
  p.add_argument("after", type=Path)
  p.add_argument("out", type=Path)
  p.add_argument("--rounds", type=int, default=5)
  p.add_argument("--what", default="", help="what the two checkouts differ by, for the record")
  args, rest = p.parse_known_args(argv)
  options = [a for a in rest if a != "--"] or DEFAULT
  if args.rounds < 1:
    p.error("--rounds must be positive")
  sides = {"before": args.before, "after": args.after}
  runs: dict[str, list[dict]] = {k: [] for k in sides}
  for _ in range(args.rounds):
    for name, checkout in sides.items():
      runs[name].append(bench_once(checkout, options))
  first = runs["after"][0]
  rec = {"what": f"python -m eden_jax.bench train {' '.join(options)}, {args.rounds} times on each checkout, "
                 f"alternating; each number is one bench's median over its timed calls. {args.what}".strip(),
         "device": first["device"], "platform": first["platform"], "cpu_count": first.get("cpu_count"),
         "cpu_model": first.get("cpu_model")}
  for name, checkout in sides.items():
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=checkout, capture_output=True,
                            text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=checkout,
                           capture_output=True, text=True).stdout.strip()
    sps = [round(r["env_steps_per_s"]) for r in runs[name]]
    rec[name] = {"commit": commit + ("+uncommitted changes" if dirty else ""), "env_steps_per_s": sps,
                 "median_env_steps_per_s": statistics.median(sps), "compile_s": [r["compile_s"] for r in runs[name]]}
  args.out.write_text(json.dumps(rec, indent=1) + "\n")
  print(f"before {rec['before']['median_env_steps_per_s']:,.0f}, after {rec['after']['median_env_steps_per_s']:,.0f} "
        f"env steps/s (medians of {args.rounds}); wrote {args.out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
