"""The paper's Table I: parameters of the RL policy, the extractor and the encoder per modality.

    python -m eden_jax.analysis.model_sizes [--out experiments/results/model_sizes]

Counts come from initializing the networks this package trains (fp32, so
MB = parameters x 4 / 2^20, the unit the paper's numbers match), for the
MiniWorld tier: image (CNN policy), detector (an ideal detector: no extractor
parameters; the paper's YOLO had 11.49 MB), position, and EDEN (grid code:
policy + LSTM encoder). Writes <out>.md and <out>.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp

from eden_jax.networks import make_actor_critic
from eden_jax.networks.cnn import ImageActorCritic
from eden_jax.networks.grid_encoder import MINIWORLD_ENCODER, count_params, init_encoder

# The paper's Table I (MiniWorld), in MB: (RL policy, pre-trained extractor, LSTM encoder, total).
PAPER = {"image": (4.29, None, None, 4.29), "detector": (0.16, 11.49, None, 11.65),
         "position": (0.16, None, None, None), "grid": (0.2, None, 0.7, 0.9)}
NAMES = {"image": "Image", "detector": "Detector (paper: YOLO)", "position": "Position", "grid": "EDEN (grid code)"}


def mb(n: int | None) -> float | None:
  return None if n is None else n * 4 / 2**20


def model_sizes(image_size: int = 96, grid_cells: int = 72, landmark_features: int = 38) -> dict:
  """{modality: {"policy", "extractor", "encoder", "total"}} in parameters (None: no such part)."""
  key = jax.random.PRNGKey(0)
  out = {}
  vector = {"detector": 2 + 2, "position": 4 + 2, "grid": grid_cells + 2 + 2}
  for modality, size in vector.items():
    net, _ = make_actor_critic(2)
    out[modality] = {"policy": count_params(net.init(key, jnp.zeros((1, size)))), "extractor": None,
                     "encoder": None}
  img = {"image": jnp.zeros((1, image_size, image_size, 3), jnp.uint8), "vector": jnp.zeros((1, 2))}
  out["image"] = {"policy": count_params(ImageActorCritic(2).init(key, img)), "extractor": None, "encoder": None}
  _, enc = init_encoder(key, MINIWORLD_ENCODER, landmark_features + 2)
  out["grid"]["encoder"] = count_params(enc)
  for row in out.values():
    row["total"] = sum(v for k, v in row.items() if v is not None)
  return {k: out[k] for k in ("image", "detector", "position", "grid")}


def to_markdown(sizes: dict) -> str:
  f = lambda x: "-" if x is None else f"{x:.2f}"
  lines = ["| input | RL policy (MB) | extractor (MB) | LSTM encoder (MB) | total (MB) | parameters | paper: policy / extractor / encoder / total (MB) |",
           "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
  for m, row in sizes.items():
    p = " / ".join(f(x) for x in PAPER[m])
    lines.append(f"| {NAMES[m]} | {f(mb(row['policy']))} | {f(mb(row['extractor']))} | {f(mb(row['encoder']))} | "
                 f"{f(mb(row['total']))} | {row['total']:,} | {p} |")
  return "\n".join(lines) + "\n"


def main(argv=None) -> int:
  p = argparse.ArgumentParser(prog="python -m eden_jax.analysis.model_sizes", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--out", type=Path, default=Path("experiments/results/model_sizes"))
  args = p.parse_args(argv)
  sizes = model_sizes()
  md = to_markdown(sizes)
  args.out.parent.mkdir(parents=True, exist_ok=True)
  args.out.with_suffix(".md").write_text(md)
  record = {m: {**row, **{f"{k}_mb": mb(v) for k, v in row.items()}, "paper_mb": dict(zip(
      ("policy", "extractor", "encoder", "total"), PAPER[m]))} for m, row in sizes.items()}
  args.out.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
  print(md, end="")
  print(f"wrote {args.out.with_suffix('.md')} and .json")
  return 0


if __name__ == "__main__":
  sys.exit(main())
