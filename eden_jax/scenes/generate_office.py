"""Writes the high-fidelity tier's scenes (`office_open`, `office_complex`): MJCF + landmark table.

The paper's Gazebo office replaces the wall tags by real objects (an office
chair, a potted plant, a human figure, ...). Here every object is a distinct
class built from upright boxes: the primitive that `mjx.ray` intersects, MJX
collides with the robot's chassis, and the JAX camera's column caster renders
exactly (cylinders have no `mjx.ray` intersection; spheres and capsules are
not in the camera's caster). Each object is an obstacle (group 1: it stops
the robot, LiDAR and sight lines) and a landmark (its table entry: class,
geoms, bounding box), read by the `landmarks` sensor as object features.

Layout: a 14 m x 10 m floor, origin at the lower-left corner, walls 2.0 m
high, the goal box (half-size 0.25 m) at (12.0, 3.0). `office_open` is one
open-plan room. `office_complex` splits it: a wall on y = 6 with door D1 at
x = 3 (from the open-plan area to the lower-left office), a wall on x = 8 below
it with door D2 at y = 1.5 (from that office to the goal office), and a wall on
x = 10 above it with door D3 at y = 8 (a meeting room); the goal office is
reached from the open-plan area only through D1 and D2, round the corner.

Rerun after changing the layout: ``python -m eden_jax.scenes.generate_office``.
"""

from __future__ import annotations

import math

from eden_jax.scenes import generate_miniworld as mw

SIZE = (14.0, 10.0)
WALL_HEIGHT = 2.0
GOAL = (12.0, 3.0)
AGENT_RADIUS = 0.33  # the Jackal's footprint (0.508 x 0.430 m) fits a circle of this radius
CAMERA_HEIGHT = 0.45
LIDAR_HEIGHT = 0.35
CONTROL_DT = 0.05  # s per env step (the paper's Gazebo step)
MAX_STEPS = 1000  # the paper's Gazebo trajectories are 1,000 steps
CLASSES = ("chair", "plant", "human", "desk", "cabinet", "bin")

# Parts of each class: (name, centre (x, y, z) in the object's frame, half sizes, rgb); z from the floor.
PARTS = {
    "chair": [
        ("base", (0.0, 0.0, 0.02), (0.28, 0.28, 0.02), (0.25, 0.25, 0.27)),
        ("column", (0.0, 0.0, 0.23), (0.04, 0.04, 0.19), (0.55, 0.55, 0.58)),
        ("seat", (0.0, 0.0, 0.45), (0.25, 0.25, 0.03), (0.12, 0.12, 0.16)),
        ("back", (-0.22, 0.0, 0.76), (0.03, 0.24, 0.28), (0.12, 0.12, 0.16)),
    ],
    "plant": [
        ("pot", (0.0, 0.0, 0.2), (0.18, 0.18, 0.2), (0.72, 0.36, 0.2)),
        ("stem", (0.0, 0.0, 0.5), (0.03, 0.03, 0.1), (0.35, 0.25, 0.12)),
        ("leaves", (0.0, 0.0, 0.95), (0.32, 0.32, 0.35), (0.16, 0.56, 0.2)),
    ],
    "human": [
        ("legs", (0.0, 0.0, 0.43), (0.12, 0.17, 0.43), (0.2, 0.25, 0.5)),
        ("torso", (0.0, 0.0, 1.16), (0.13, 0.23, 0.3), (0.8, 0.3, 0.3)),
        ("head", (0.0, 0.0, 1.6), (0.1, 0.09, 0.13), (0.9, 0.72, 0.56)),
    ],
    "desk": [
        ("top", (0.0, 0.0, 0.73), (0.6, 0.35, 0.02), (0.62, 0.46, 0.3)),
        ("left", (0.0, -0.33, 0.355), (0.58, 0.02, 0.355), (0.55, 0.4, 0.26)),
        ("right", (0.0, 0.33, 0.355), (0.58, 0.02, 0.355), (0.55, 0.4, 0.26)),
    ],
    "cabinet": [
        ("body", (0.0, 0.0, 0.65), (0.25, 0.4, 0.65), (0.5, 0.55, 0.62)),
        ("handle", (0.26, 0.0, 0.9), (0.01, 0.15, 0.02), (0.85, 0.85, 0.85)),
    ],
    "bin": [
        ("body", (0.0, 0.0, 0.22), (0.16, 0.16, 0.22), (0.2, 0.42, 0.32)),
    ],
}

# (class, x, y, yaw in degrees: multiples of 90, so that every part stays an axis-aligned box).
OPEN_OBJECTS = [
    ("chair", 2.0, 8.8, 0), ("plant", 0.6, 0.6, 0), ("human", 7.0, 9.2, 270), ("desk", 4.5, 9.4, 0),
    ("cabinet", 13.55, 8.0, 180), ("bin", 13.5, 0.5, 0), ("plant", 13.3, 9.3, 0), ("chair", 9.5, 0.6, 90),
    ("human", 0.6, 5.0, 0), ("desk", 6.5, 0.45, 0), ("cabinet", 0.45, 2.6, 0), ("bin", 10.8, 9.5, 0),
]
COMPLEX_OBJECTS = [
    ("chair", 2.0, 8.8, 0), ("plant", 0.6, 0.6, 0), ("human", 6.5, 9.2, 270), ("desk", 4.5, 9.4, 0),
    ("cabinet", 13.55, 8.5, 180), ("bin", 13.5, 0.5, 0), ("plant", 13.3, 9.5, 0), ("chair", 7.4, 0.6, 90),
    ("human", 0.6, 4.5, 0), ("desk", 4.5, 0.45, 0), ("cabinet", 9.2, 4.5, 0), ("bin", 10.5, 5.6, 0),
    ("plant", 7.5, 5.5, 0), ("chair", 12.0, 6.6, 270),
]


def _rotate(x, y, yaw_deg):
  c, s = round(math.cos(math.radians(yaw_deg))), round(math.sin(math.radians(yaw_deg)))
  return c * x - s * y, s * x + c * y


def make_object(i: int, cls: str, x: float, y: float, yaw_deg: int):
  """(table entry, MJCF lines) of object `i`: its parts as obstacle boxes, and its bounding box."""
  if yaw_deg % 90:
    raise ValueError(f"object {i} ({cls}): yaw {yaw_deg} is not a multiple of 90 degrees")
  lines, names, lo, hi = [], [], [math.inf] * 3, [-math.inf] * 3
  for part, (px, py, pz), (hx, hy, hz), rgb in PARTS[cls]:
    dx, dy = _rotate(px, py, yaw_deg)
    if yaw_deg % 180:
      hx, hy = hy, hx
    pos, half = (x + dx, y + dy, pz), (hx, hy, hz)
    name = f"obj_{i:02d}_{cls}_{part}"
    names.append(name)
    lines.append(f'    <geom name="{name}" type="box" group="1" contype="0" conaffinity="1" '
                 f'rgba="{mw._f(rgb)} 1" pos="{mw._f(pos)}" size="{mw._f(half)}"/>')
    lo = [min(a, p - h) for a, p, h in zip(lo, pos, half)]
    hi = [max(a, p + h) for a, p, h in zip(hi, pos, half)]
  entry = {"id": i, "class": cls, "geoms": names,
           "centre": [round((a + b) / 2, 6) for a, b in zip(lo, hi)],
           "half_size": [round((b - a) / 2, 6) for a, b in zip(lo, hi)]}
  return entry, lines


def _complex_walls():
  w = mw.DOOR_WIDTH / 2
  t = mw.INNER_T
  h = WALL_HEIGHT / 2

  def seg_x(name, x, y0, y1):
    return (name, (x, (y0 + y1) / 2, h), (t, (y1 - y0) / 2, h))

  def seg_y(name, y, x0, x1):
    return (name, ((x0 + x1) / 2, y, h), ((x1 - x0) / 2, t, h))

  return [
      seg_y("wall_y6_west", 6.0, 0.0, 3.0 - w),
      seg_y("wall_y6_east", 6.0, 3.0 + w, 14.0),
      seg_x("wall_x8_low", 8.0, 0.0, 1.5 - w),
      seg_x("wall_x8_high", 8.0, 1.5 + w, 6.0 - t),
      seg_x("wall_x10_low", 10.0, 6.0 + t, 8.0 - w),
      seg_x("wall_x10_high", 10.0, 8.0 + w, 10.0),
  ]


COMPLEX_DOORS = {"D1": (3.0, 6.0), "D2": (8.0, 1.5), "D3": (10.0, 8.0)}


def write(name: str, walls, objects, doors) -> None:
  objs = [make_object(i, *o) for i, o in enumerate(objects)]
  mw.write_scene(name, mw._outer_walls(*SIZE, height=WALL_HEIGHT) + walls, [],
                 {k: (x, y, None) for k, (x, y) in doors.items()}, size=SIZE, wall_height=WALL_HEIGHT,
                 goal=GOAL, agent_radius=AGENT_RADIUS, camera_height=CAMERA_HEIGHT, lidar_height=LIDAR_HEIGHT,
                 objects=objs, object_classes=CLASSES, tier="gazebo",
                 # Kinematic-tier speeds per step of CONTROL_DT: the Jackal's 1.0 m/s and pi/4 rad/s.
                 motion={"v_max": 1.0 * CONTROL_DT, "w_max": math.pi / 4 * CONTROL_DT},
                 grid_spacing=10.0, max_steps=MAX_STEPS, generator="generate_office.py")


def main() -> None:
  write("office_open", [], OPEN_OBJECTS, {})
  write("office_complex", _complex_walls(), COMPLEX_OBJECTS, COMPLEX_DOORS)
  print(f"wrote office_open and office_complex to {mw.HERE}")


if __name__ == "__main__":
  main()
