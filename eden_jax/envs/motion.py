"""The paper's movement scheme (appendix "Movement Scheme"): acceleration -> velocity -> arc.

Actions are accelerations a, alpha in [-1, 1]. Velocities are smoothed and
clipped in normalized units,

    v_t = clip(v_{t-1} + beta_v a, -1, 1),   w_t = clip(w_{t-1} + beta_w alpha, -1, 1),

then scaled by v_max (m per step) and w_max (rad per step). The agent moves on
a circular arc of length v with central angle w:

    r = v / w,   d = 2 r sin(w / 2)   (chord),
    x = x0 + d cos(theta0 + w / 2),   y = y0 + d sin(theta0 + w / 2),   theta = theta0 + w.

We write the chord as d = v sinc(w / 2) (sinc(u) = sin(u) / u), which equals
2 (v / w) sin(w / 2) for w != 0 and tends to v as w -> 0 (straight line),
without ever dividing by zero.
"""

from __future__ import annotations

import jax.numpy as jnp


def update_velocity(vel: jnp.ndarray, accel: jnp.ndarray, beta: jnp.ndarray | tuple[float, float]) -> jnp.ndarray:
  """Normalized velocity update: clip(vel + beta * accel, -1, 1). Shapes (..., 2)."""
  return jnp.clip(vel + jnp.asarray(beta, vel.dtype) * accel, -1.0, 1.0)


def arc_move(pose: jnp.ndarray, v: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
  """Pose after moving along an arc.

  Args:
    pose: (..., 3) x, y (m), theta (rad).
    v: (...,) arc length (m) this step.
    w: (...,) heading change (rad) this step.

  Returns:
    (..., 3) new pose; theta is wrapped to [-pi, pi).
  """
  x0, y0, th0 = pose[..., 0], pose[..., 1], pose[..., 2]
  chord = v * jnp.sinc(w / (2 * jnp.pi))  # jnp.sinc(u) = sin(pi u) / (pi u)
  mid = th0 + w / 2
  theta = th0 + w
  theta = (theta + jnp.pi) % (2 * jnp.pi) - jnp.pi
  return jnp.stack([x0 + chord * jnp.cos(mid), y0 + chord * jnp.sin(mid), theta], axis=-1)
