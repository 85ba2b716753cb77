"""Rate maps of grid cells (ground truth or predicted) and the paper's heatmap figure.

A rate map is the mean activation of one cell over the samples whose position
falls in each bin of a regular grid over the arena; bins never visited are
NaN (and masked out of gridness). The paper's figure shows 8 cells over the
10 x 10 regions of the arena, predicted beside ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eden_jax.scenes import Scene


def rate_maps(positions: np.ndarray, activations: np.ndarray, arena: tuple[float, float, float, float],
              bins: int | tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
  """(maps [C, nx, ny] of mean activation per bin, NaN where unvisited; visits [nx, ny]).

  positions [N, 2] in metres, activations [N, C].
  """
  positions = np.asarray(positions, np.float64).reshape(-1, 2)
  act = np.asarray(activations, np.float64).reshape(positions.shape[0], -1)
  nx, ny = (bins, bins) if isinstance(bins, int) else bins
  xmin, ymin, xmax, ymax = arena
  ix = np.clip(((positions[:, 0] - xmin) / (xmax - xmin) * nx).astype(int), 0, nx - 1)
  iy = np.clip(((positions[:, 1] - ymin) / (ymax - ymin) * ny).astype(int), 0, ny - 1)
  flat = ix * ny + iy
  visits = np.bincount(flat, minlength=nx * ny).astype(np.float64)
  sums = np.stack([np.bincount(flat, weights=act[:, c], minlength=nx * ny) for c in range(act.shape[1])])
  with np.errstate(invalid="ignore", divide="ignore"):
    maps = np.where(visits > 0, sums / visits, np.nan)
  return maps.reshape(-1, nx, ny), visits.reshape(nx, ny)


def pick_cells(num_cells: int, count: int = 8) -> list[int]:
  """`count` cells spread evenly over the modules (cells are ordered module by module)."""
  return [int(round(i)) for i in np.linspace(0, num_cells - 1, count)]


def write_heatmaps(scene: Scene, positions, predicted, ground_truth, out: str | Path, cells=None,
                   bins: int = 10, title: str = "") -> dict:
  """The paper's figure: ground-truth (top) and predicted (bottom) rate maps of 8 cells; PNG + JSON."""
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  cells = cells or pick_cells(np.asarray(ground_truth).shape[-1])
  gt, visits = rate_maps(positions, np.asarray(ground_truth)[..., cells], scene.arena, bins)
  pr, _ = rate_maps(positions, np.asarray(predicted)[..., cells], scene.arena, bins)
  fig, axes = plt.subplots(2, len(cells), figsize=(2.0 * len(cells), 4.4), squeeze=False)
  extent = (scene.arena[0], scene.arena[2], scene.arena[1], scene.arena[3])
  for j, c in enumerate(cells):
    for i, (m, name) in enumerate(((gt[j], "ground truth"), (pr[j], "predicted"))):
      ax = axes[i, j]
      ax.imshow(m.T, origin="lower", extent=extent, vmin=-1, vmax=1, cmap="viridis")
      ax.set_xticks([])
      ax.set_yticks([])
      if i == 0:
        ax.set_title(f"cell {c}", fontsize=9)
      if j == 0:
        ax.set_ylabel(name)
  if title:
    fig.suptitle(title, fontsize=10)
  fig.tight_layout()
  out = Path(out)
  out.parent.mkdir(parents=True, exist_ok=True)
  fig.savefig(out, dpi=110)
  plt.close(fig)
  ok = np.isfinite(gt) & np.isfinite(pr)
  corr = [float(np.corrcoef(gt[j][ok[j]], pr[j][ok[j]])[0, 1]) if ok[j].sum() > 2 else None
          for j in range(len(cells))]
  record = {"cells": cells, "bins": bins, "ground_truth": np.nan_to_num(gt, nan=0.0).round(4).tolist(),
            "predicted": np.nan_to_num(pr, nan=0.0).round(4).tolist(), "visits": visits.astype(int).tolist(),
            "map_correlation": corr}
  out.with_suffix(".json").write_text(__import__("json").dumps(record) + "\n")
  return record
