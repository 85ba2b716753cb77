"""Writes the MiniWorld-tier scenes (`open_room`, `complex_room`): MJCF + landmark table.

The shipped `.xml`/`.json` files were written by this script; rerun it after
changing the layout (``python -m eden_jax.scenes.generate_miniworld``). The
loader (`eden_jax.scenes.load_scene`) never calls it: it reads the files and
checks the table against the MJCF, so hand-written scenes work the same way.

Layout (docs/design.md): a 10 m x 10 m arena, origin at the lower-left corner, x
right, y up, walls 1.5 m high. Goal box (half-size 0.25 m) centred at
(7.5, 2.5). `complex_room` adds interior walls on x = 5 and y = 5 with three
1.2 m doors: D1 on x = 5 in the upper half, D2 on y = 5 in the left half, D3 on
x = 5 in the lower half, so the goal room (lower right) is reached only through
D3. 22 tags (0.5 m squares, centre 1.0 m high) sit on wall faces.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from eden_jax.scenes.procedural import tag_palette

HERE = Path(__file__).parent

WALL_HEIGHT = 1.5
OUTER_T = 0.1  # half thickness of outer walls (m)
INNER_T = 0.05  # half thickness of interior walls (m)
TAG_HALF = 0.25  # half side of a tag (m)
TAG_HALF_T = 0.005  # half thickness of a tag (m)
TAG_Z = 1.0  # height of tag centres (m)
DOOR_WIDTH = 1.2
GOAL = (7.5, 2.5)
GOAL_HALF = 0.25
AGENT_RADIUS = 0.25
CAMERA_HEIGHT = 0.6
LIDAR_HEIGHT = 0.3
FOV_DEG = 60.0

# Distinct flat colours for the 22 tags (used by renderers to tell tags apart).
def _tag_rgba(i: int) -> str:
  r, g, b = tag_palette(i + 1)[i]
  return f"{r:.3f} {g:.3f} {b:.3f} 1"


def _outer_walls(lx: float = 10.0, ly: float = 10.0, height: float = WALL_HEIGHT):
  T, H = OUTER_T, height / 2
  return [
      ("wall_south", (lx / 2, -T, H), (lx / 2 + 2 * T, T, H)),
      ("wall_north", (lx / 2, ly + T, H), (lx / 2 + 2 * T, T, H)),
      ("wall_west", (-T, ly / 2, H), (T, ly / 2 + 2 * T, H)),
      ("wall_east", (lx + T, ly / 2, H), (T, ly / 2 + 2 * T, H)),
  ]


def _segment_x(name, x, y0, y1):
  """Interior wall on the line x = const from y0 to y1."""
  return (name, (x, (y0 + y1) / 2, WALL_HEIGHT / 2), (INNER_T, (y1 - y0) / 2, WALL_HEIGHT / 2))


def _segment_y(name, y, x0, x1):
  return (name, ((x0 + x1) / 2, y, WALL_HEIGHT / 2), ((x1 - x0) / 2, INNER_T, WALL_HEIGHT / 2))


def _doors():
  w = DOOR_WIDTH / 2
  return {
      "D1": (5.0, 7.5, (7.5 - w, 7.5 + w)),
      "D2": (2.5, 5.0, (2.5 - w, 2.5 + w)),
      "D3": (5.0, 2.5, (2.5 - w, 2.5 + w)),
  }


def _interior_walls():
  d = _doors()
  d1, d2, d3 = d["D1"][2], d["D2"][2], d["D3"][2]
  return [
      _segment_x("wall_x5_low", 5.0, 0.0, d3[0]),
      _segment_x("wall_x5_mid", 5.0, d3[1], d1[0]),
      _segment_x("wall_x5_high", 5.0, d1[1], 10.0),
      _segment_y("wall_y5_west", 5.0, 0.0, d2[0]),
      _segment_y("wall_y5_mid", 5.0, d2[1], 5.0 - INNER_T),
      _segment_y("wall_y5_east", 5.0, 5.0 + INNER_T, 10.0),
  ]


def _tag(face_point, normal):
  """A tag on the wall face through `face_point` (x, y) with outward normal (nx, ny)."""
  n = np.array([normal[0], normal[1], 0.0])
  centre_geom = np.array([face_point[0], face_point[1], TAG_Z]) + n * TAG_HALF_T
  front = centre_geom + n * TAG_HALF_T
  up = np.array([0.0, 0.0, 1.0])
  right = np.cross(-n, up)  # the viewer's right when looking at the tag
  corners = [
      front - right * TAG_HALF + up * TAG_HALF,  # top-left
      front + right * TAG_HALF + up * TAG_HALF,  # top-right
      front + right * TAG_HALF - up * TAG_HALF,  # bottom-right
      front - right * TAG_HALF - up * TAG_HALF,  # bottom-left
  ]
  size = (TAG_HALF_T, TAG_HALF, TAG_HALF) if abs(n[0]) > 0.5 else (TAG_HALF, TAG_HALF_T, TAG_HALF)
  return centre_geom, size, front, corners, n


def _open_room_tags():
  tags = []
  for i in range(6):  # south and north walls: 6 each
    x = (i + 0.5) * 10 / 6
    tags.append(((x, 0.0), (0, 1)))
    tags.append(((x, 10.0), (0, -1)))
  for i in range(5):  # west and east walls: 5 each
    y = (i + 0.5) * 2.0
    tags.append(((0.0, y), (1, 0)))
    tags.append(((10.0, y), (-1, 0)))
  return tags


def _complex_room_tags():
  tags = []
  for c in (1.25, 3.75, 6.25, 8.75):  # 4 per outer wall, two per room
    tags.append(((c, 0.0), (0, 1)))
    tags.append(((c, 10.0), (0, -1)))
    tags.append(((0.0, c), (1, 0)))
    tags.append(((10.0, c), (-1, 0)))
  t = INNER_T
  tags += [
      ((5.0 - t, 4.2), (-1, 0)),  # LL, west face of x = 5
      ((5.0 + t, 5.8), (1, 0)),  # UR, east face of x = 5
      ((5.0 - t, 9.0), (-1, 0)),  # UL
      ((5.0 + t, 1.0), (1, 0)),  # LR (goal room)
      ((4.2, 5.0 + t), (0, 1)),  # UL, north face of y = 5
      ((7.5, 5.0 - t), (0, -1)),  # LR, south face of y = 5
  ]
  return tags


def _f(v):
  return " ".join(f"{x:.6g}" for x in v)


def write_scene(name: str, walls, tags, doors, *, size=(10.0, 10.0), wall_height=WALL_HEIGHT, goal=GOAL,
                agent_radius=AGENT_RADIUS, camera_height=CAMERA_HEIGHT, lidar_height=LIDAR_HEIGHT, objects=(),
                object_classes=(), tier="miniworld", motion=None, grid_spacing=5.0, max_steps=None,
                generator="generate_miniworld.py") -> None:
  """Writes `name`.xml and `name`.json. `objects`: (table entry, MJCF geom lines) pairs of object landmarks
  (`generate_office`); the MiniWorld scenes have none."""
  lx, ly = size
  geoms, landmarks = [], []
  for wname, pos, wsize in walls:
    geoms.append(
        f'    <geom name="{wname}" type="box" group="1" material="wall" '
        f'contype="0" conaffinity="1" pos="{_f(pos)}" size="{_f(wsize)}"/>'
    )
  for i, (pt, nrm) in enumerate(tags):
    cg, tsize, front, corners, n = _tag(pt, nrm)
    geoms.append(
        f'    <geom name="tag_{i:02d}" type="box" group="2" contype="0" conaffinity="0" '
        f'rgba="{_tag_rgba(i)}" pos="{_f(cg)}" size="{_f(tsize)}"/>'
    )
    landmarks.append({
        "id": i,
        "geom": f"tag_{i:02d}",
        "centre": [round(float(x), 6) for x in front],
        "corners": [[round(float(x), 6) for x in c] for c in corners],
        "normal": [float(x) for x in n],
    })
  for _, lines in objects:
    geoms.extend(lines)
  xml = f"""<mujoco model="{name}">
  <!-- Written by eden_jax/scenes/{generator}; see scenes/README.md for the conventions. -->
  <option timestep="0.05"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <!-- mjx.ray needs at least one material in the model. -->
    <material name="wall" rgba="0.75 0.72 0.65 1"/>
    <material name="floor" rgba="0.35 0.35 0.38 1"/>
    <material name="goal" rgba="0.1 0.2 0.9 1"/>
  </asset>
  <worldbody>
    <light pos="{_f((lx / 2, ly / 2, 8))}" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" group="0" material="floor" contype="0" conaffinity="0" pos="{_f((lx / 2, ly / 2, 0))}" size="{_f((lx / 2, ly / 2, 0.1))}"/>
    <geom name="ceiling" type="box" group="4" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0" pos="{_f((lx / 2, ly / 2))} {wall_height + 0.01}" size="{_f((lx / 2, ly / 2))} 0.01"/>
{chr(10).join(geoms)}
    <geom name="goal" type="box" group="3" material="goal" contype="0" conaffinity="0" pos="{goal[0]} {goal[1]} {GOAL_HALF}" size="{GOAL_HALF} {GOAL_HALF} {GOAL_HALF}"/>
    <body name="agent" mocap="true" pos="1 1 {agent_radius}">
      <geom name="agent" type="sphere" group="0" size="{agent_radius}" rgba="0.9 0.1 0.1 1" contype="1" conaffinity="0"/>
      <camera name="eye" pos="0 0 {camera_height - agent_radius:.6g}" xyaxes="0 -1 0 0 0 1" fovy="{FOV_DEG}"/>
      <site name="lidar" pos="0 0 {lidar_height - agent_radius:.6g}" size="0.02"/>
    </body>
  </worldbody>
</mujoco>
"""
  table = {
      "name": name,
      "mjcf": f"{name}.xml",
      "tier": tier,
      "arena": {"xmin": 0.0, "ymin": 0.0, "xmax": float(lx), "ymax": float(ly)},
      "goal": {"geom": "goal", "centre": [goal[0], goal[1]], "success_radius": 0.6},
      "motion": motion or {"v_max": 0.5, "w_max": math.pi / 4},
      "grid": {"max_spacing": grid_spacing},
  }
  if max_steps is not None:
    table["max_steps"] = max_steps
  table["doors"] = [{"name": k, "centre": [v[0], v[1]], "width": DOOR_WIDTH} for k, v in doors.items()]
  table["landmarks"] = landmarks
  if objects:
    table["object_classes"] = list(object_classes)
    table["objects"] = [entry for entry, _ in objects]
  (HERE / f"{name}.xml").write_text(xml)
  (HERE / f"{name}.json").write_text(_dump(table))


def _dump(table: dict) -> str:
  """JSON with one line per door and per landmark, so a diff shows which changed."""
  lines = ["{"]
  items = list(table.items())
  for k, (key, val) in enumerate(items):
    end = "," if k < len(items) - 1 else ""
    if isinstance(val, list):
      rows = [f"    {json.dumps(v)}" for v in val]
      lines.append(f'  "{key}": [\n' + ",\n".join(rows) + f"\n  ]{end}")
    else:
      lines.append(f'  "{key}": {json.dumps(val)}{end}')
  return "\n".join(lines) + "\n}\n"


def main() -> None:
  write_scene("open_room", _outer_walls(), _open_room_tags(), {})
  write_scene("complex_room", _outer_walls() + _interior_walls(), _complex_room_tags(), _doors())
  print(f"wrote open_room and complex_room to {HERE}")


if __name__ == "__main__":
  main()
