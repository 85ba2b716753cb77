"""How good is an encoder: heatmaps, gridness, position decoding and darkness, as PNG + JSON.

`analyze_encoder` runs an encoder over fresh random-agent episodes (windows
that start at an episode's first step) and writes, into one folder,

* ``heatmaps.png/.json``: 8 cells, ground truth vs prediction, over 10 x 10 regions;
* ``gridness.png/.json``: the gridness of every cell's rate map (0.2 m bins),
  predicted vs ground truth, and the fraction of cells within 0.2 of their
  ground-truth cell;
* ``decoding.png/.json``: the position decoded by nearest neighbour in a table
  of ground-truth codes on a 5 cm lattice of free space, and the heading from
  the predicted [sin, cos], against the step in the episode;
* ``darkness.png/.json``: the same with landmark features zeroed from step
  `darkness_after` on, against steps since the last landmark sighting;
* ``summary.json``: the headline numbers.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from eden_jax.analysis import gridness as gridness_lib
from eden_jax.analysis.decoding import code_table, decode
from eden_jax.analysis.rate_maps import rate_maps, write_heatmaps
from eden_jax.scenes import Scene


def _plt():
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  return plt


def step_in_episode(starts: np.ndarray) -> np.ndarray:
  """[N, T] index of each step within its episode (0 at a start), from the windows' start flags."""
  starts = np.asarray(starts) > 0
  out = np.zeros(starts.shape, np.int64)
  for t in range(1, starts.shape[1]):
    out[:, t] = np.where(starts[:, t], 0, out[:, t - 1] + 1)
  return out


def steps_since_landmark(inputs: np.ndarray, starts: np.ndarray, landmark_size: int) -> np.ndarray:
  """[N, T] steps since a landmark was last seen in this episode (0 while one is in view).

  Before the first sighting of an episode, the count runs from its start.
  """
  seen = np.any(np.asarray(inputs)[..., :landmark_size] != 0, axis=-1)
  starts = np.asarray(starts) > 0
  out = np.zeros(seen.shape, np.int64)
  for t in range(seen.shape[1]):
    prev = np.where(starts[:, t], 0, out[:, t - 1] + 1) if t else np.zeros(seen.shape[0], np.int64)
    out[:, t] = np.where(seen[:, t], 0, prev)
  return out


def darken(inputs: np.ndarray, after: int, landmark_size: int) -> np.ndarray:
  """Copy of windows [N, T, in] with the landmark features zeroed at window steps >= `after`."""
  x = np.array(inputs, copy=True)
  x[:, after:, :landmark_size] = 0.0
  return x


def _by_index(values: np.ndarray, index: np.ndarray, max_index: int) -> dict:
  """Median, mean, 90th percentile and count of `values` per integer index 0..max_index."""
  rows = {"index": [], "median": [], "mean": [], "p90": [], "n": []}
  for i in range(max_index + 1):
    v = values[index == i]
    if v.size == 0:
      continue
    rows["index"].append(i)
    rows["median"].append(float(np.median(v)))
    rows["mean"].append(float(np.mean(v)))
    rows["p90"].append(float(np.percentile(v, 90)))
    rows["n"].append(int(v.size))
  return rows


def heading_error(pred: np.ndarray, theta: np.ndarray) -> np.ndarray:
  """|angle| in radians between the predicted [sin, cos] and the true heading."""
  est = np.arctan2(pred[..., 0], pred[..., 1])
  return np.abs(np.angle(np.exp(1j * (est - theta))))


def decoding_errors(pred: np.ndarray, poses: np.ndarray, table, grid_cells: int) -> tuple[np.ndarray, np.ndarray]:
  """(position error [N, T] in m, heading error [N, T] in rad) of predictions [N, T, 74]."""
  n, t = pred.shape[:2]
  xy = decode(pred[..., :grid_cells].reshape(n * t, -1), table).reshape(n, t, 2)
  return np.linalg.norm(xy - poses[..., :2], axis=-1), heading_error(pred[..., grid_cells:], poses[..., 2])


def compare_gridness(scene: Scene, positions, predicted, ground_truth, bin_size: float = 0.2) -> dict:
  """Gridness of every cell's rate map, predicted and ground truth (unvisited bins masked)."""
  xmin, ymin, xmax, ymax = scene.arena
  bins = (max(4, int(round((xmax - xmin) / bin_size))), max(4, int(round((ymax - ymin) / bin_size))))
  gt_maps, visits = rate_maps(positions, ground_truth, scene.arena, bins)
  pr_maps, _ = rate_maps(positions, predicted, scene.arena, bins)
  valid = visits > 0
  gt_s = [gridness_lib.gridness(m, valid)["score"] for m in gt_maps]
  pr_s = [gridness_lib.gridness(m, valid)["score"] for m in pr_maps]
  diff = np.abs(np.array(pr_s) - np.array(gt_s))
  return {"bin_size_m": bin_size, "bins": list(bins), "ground_truth": gt_s, "predicted": pr_s,
          "abs_difference": diff.tolist(),
          "fraction_within_0.2": float(np.mean(np.nan_to_num(diff, nan=np.inf) <= 0.2)),
          "visited_fraction": float(valid.mean())}


def analyze_encoder(module, params, scene: Scene, cells, data: dict, out_dir: str | Path,
                    darkness_after: int = 100, label: str = "") -> dict:
  """Writes the figures and JSON of the module docstring for windows `data` (inputs, targets, starts,
  poses, as `eden_jax.encoder.dataset.collect` returns them); returns the summary."""
  from eden_jax.encoder.supervised import predict_windows

  out = Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  g = int(cells.spacing.shape[0])
  landmark_size = data["inputs"].shape[-1] - 2
  run = lambda x: np.asarray(jax.device_get(predict_windows(module, params, x, data["targets"], data["starts"],
                                                             grid_cells=g)[1]))
  pred = run(data["inputs"])
  poses, targets = np.asarray(data["poses"]), np.asarray(data["targets"])
  xy = poses[..., :2].reshape(-1, 2)

  heat = write_heatmaps(scene, xy, pred.reshape(-1, pred.shape[-1])[:, :g], targets.reshape(-1, targets.shape[-1])[:, :g],
                        out / "heatmaps.png", title=label)

  grid = compare_gridness(scene, xy, pred.reshape(-1, pred.shape[-1])[:, :g],
                          targets.reshape(-1, targets.shape[-1])[:, :g])
  (out / "gridness.json").write_text(json.dumps(grid, indent=1) + "\n")
  plt = _plt()
  fig, ax = plt.subplots(figsize=(4.2, 4))
  ax.scatter(grid["ground_truth"], grid["predicted"], s=12)
  scores = np.array(grid["ground_truth"] + grid["predicted"], dtype=np.float64)
  scores = scores[np.isfinite(scores)]
  lim = [float(scores.min()) - 0.1, float(scores.max()) + 0.1] if scores.size else [-1.0, 2.0]
  ax.plot(lim, lim, "k--", lw=0.8)
  ax.fill_between(lim, np.array(lim) - 0.2, np.array(lim) + 0.2, color="k", alpha=0.08)
  ax.set_xlabel("gridness, ground-truth cell")
  ax.set_ylabel("gridness, predicted cell")
  ax.set_title(f"{grid['fraction_within_0.2']:.0%} of cells within 0.2", fontsize=10)
  fig.tight_layout()
  fig.savefig(out / "gridness.png", dpi=110)
  plt.close(fig)

  table = code_table(scene, cells, 0.05)
  step = step_in_episode(data["starts"])
  pos_err, hd_err = decoding_errors(pred, poses, table, g)
  t_max = int(step.max())
  by_step = {"position_error_m": _by_index(pos_err, step, t_max), "heading_error_rad": _by_index(hd_err, step, t_max)}
  (out / "decoding.json").write_text(json.dumps({"lattice_m": 0.05, **by_step}) + "\n")

  dark_inputs = darken(data["inputs"], darkness_after, landmark_size)
  dark_err, _ = decoding_errors(run(dark_inputs), poses, table, g)
  since = steps_since_landmark(data["inputs"], data["starts"], landmark_size)
  since_dark = steps_since_landmark(dark_inputs, data["starts"], landmark_size)
  cap = int(min(since_dark.max(), 400))
  dark = {"darkness_after_step": darkness_after,
          "light": _by_index(pos_err, np.minimum(since, cap), cap),
          "dark": _by_index(dark_err, np.minimum(since_dark, cap), cap),
          "dark_by_step": _by_index(dark_err, step, t_max)}
  (out / "darkness.json").write_text(json.dumps(dark) + "\n")

  fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
  for name, rows in by_step.items():
    ax = axes[0] if name.startswith("position") else axes[0].twinx()
    ax.plot(rows["index"], rows["median"], label=name.replace("_", " "), color="C0" if ax is axes[0] else "C1")
    ax.set_ylabel(name.replace("_", " ") + " (median)")
  axes[0].set_xlabel("step in episode")
  axes[0].set_title("decoding error", fontsize=10)
  for name, rows in (("landmarks on", dark["light"]), (f"dark after step {darkness_after}", dark["dark"])):
    axes[1].plot(rows["index"], rows["median"], label=name)
  axes[1].set_xlabel("steps since the last landmark")
  axes[1].set_ylabel("position error, median (m)")
  axes[1].legend(fontsize=8)
  fig.tight_layout()
  fig.savefig(out / "decoding.png", dpi=110)
  plt.close(fig)
  fig, ax = plt.subplots(figsize=(5, 3.6))
  rows = dark["dark_by_step"]
  ax.plot(rows["index"], rows["median"], label=f"landmarks zeroed from step {darkness_after}")
  ax.plot(by_step["position_error_m"]["index"], by_step["position_error_m"]["median"], label="landmarks on")
  ax.axvline(darkness_after, color="k", lw=0.6, ls=":")
  ax.set_xlabel("step in episode")
  ax.set_ylabel("position error, median (m)")
  ax.legend(fontsize=8)
  fig.tight_layout()
  fig.savefig(out / "darkness.png", dpi=110)
  plt.close(fig)

  last = by_step["position_error_m"]
  summary = {
      "label": label,
      "windows": int(pred.shape[0]),
      "window_length": int(pred.shape[1]),
      "code_mse": float(np.mean((pred - targets) ** 2)),
      "median_position_error_m_at_last_step": last["median"][-1],
      "last_step_in_episode": last["index"][-1] + 1,
      "episodes_reaching_last_step": last["n"][-1],
      "median_position_error_m_all_steps": float(np.median(pos_err)),
      "median_heading_error_deg_all_steps": float(np.degrees(np.median(hd_err))),
      "gridness_fraction_within_0.2": grid["fraction_within_0.2"],
      "heatmap_correlation_mean": float(np.nanmean([c for c in heat["map_correlation"] if c is not None])),
      "darkness_after_step": darkness_after,
      "median_position_error_m_at_last_step_dark": dark["dark_by_step"]["median"][-1],
  }
  (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
  return summary
