"""Gridness of rate maps (Sargolini et al. 2006; Banino et al. 2018's variant).

For a rate map, the spatial autocorrelogram (a Pearson correlation for every
lag, over the bins both shifted copies cover) is correlated with its own
rotations by 30, 60, 90, 120 and 150 degrees inside an annulus around the
centre; the score is min(r60, r120) - max(r30, r90, r150), maximized over a
few annulus sizes (as Banino et al. do). A hexagonal grid scores high (up to
2); a smooth random map scores near 0.

Host-side NumPy/SciPy: analysis, not the jitted path.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage, signal


def autocorrelogram(rate_map: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
  """Pearson spatial autocorrelation of an (nx, ny) map for every lag: (2nx - 1, 2ny - 1).

  `valid` masks bins that were never visited (False); lags with fewer than 20
  overlapping bins are NaN.
  """
  x = np.nan_to_num(np.asarray(rate_map, dtype=np.float64))
  m = np.ones_like(x) if valid is None else np.asarray(valid, dtype=np.float64)
  x = x * m
  corr = lambda a, b: signal.fftconvolve(a, b[::-1, ::-1], mode="full")
  n = corr(m, m)
  sx, sy = corr(x, m), corr(m, x)
  sxx, syy = corr(x * x, m), corr(m, x * x)
  sxy = corr(x, x)
  with np.errstate(invalid="ignore", divide="ignore"):
    num = n * sxy - sx * sy
    den = np.sqrt(np.maximum(n * sxx - sx**2, 0) * np.maximum(n * syy - sy**2, 0))
    ac = num / den
  ac[(np.round(n) < 20) | ~np.isfinite(ac)] = np.nan
  return ac


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
  ok = np.isfinite(a) & np.isfinite(b)
  if ok.sum() < 3:
    return float("nan")
  a, b = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
  d = np.sqrt((a * a).sum() * (b * b).sum())
  return float((a * b).sum() / d) if d > 0 else float("nan")


def gridness(rate_map: np.ndarray, valid: np.ndarray | None = None,
             annuli: tuple[tuple[float, float], ...] | None = None) -> dict:
  """Gridness score of one (nx, ny) rate map.

  Args:
    annuli: (inner, outer) radii as fractions of the map's half size; default
      inner 0.2 and outer from 0.4 to 1.0 in 7 steps; the best score is kept.

  Returns:
    {"score", "r": {30: .., 60: .., ...} of the best annulus, "annulus"}.
  """
  ac = autocorrelogram(rate_map, valid)
  cx, cy = (np.array(ac.shape) - 1) / 2
  yy, xx = np.meshgrid(np.arange(ac.shape[1]) - cy, np.arange(ac.shape[0]) - cx)
  radius = np.hypot(xx, yy)
  half = min(rate_map.shape) / 1.0
  annuli = annuli or tuple((0.2, o) for o in np.linspace(0.4, 1.0, 7))
  filled = np.nan_to_num(ac)
  rotated = {a: ndimage.rotate(filled, a, reshape=False, order=3, mode="constant", cval=0.0)
             for a in (30, 60, 90, 120, 150)}
  nan_rot = {a: ndimage.rotate(np.isnan(ac).astype(float), a, reshape=False, order=0, cval=1.0) > 0.5
             for a in rotated}
  best = {"score": -np.inf, "r": {}, "annulus": None}
  for inner, outer in annuli:
    ring = (radius >= inner * half) & (radius <= outer * half) & np.isfinite(ac)
    r = {}
    for a, rot in rotated.items():
      sel = ring & ~nan_rot[a]
      r[a] = _pearson(ac[sel], rot[sel])
    score = min(r[60], r[120]) - max(r[30], r[90], r[150])
    if np.isfinite(score) and score > best["score"]:
      best = {"score": float(score), "r": r, "annulus": (float(inner), float(outer))}
  if best["annulus"] is None:
    best["score"] = float("nan")
  return best
