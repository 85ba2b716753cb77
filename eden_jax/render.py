"""Videos of evaluation episodes: ``python -m eden_jax.render RUN_DIR``.

Runs the trained policy of RUN_DIR (its first seed unless ``--run-seed``, deterministic) for a few
episodes of its own env, then draws every step with `mujoco.Renderer`: the top
view of the floorplan with the agent, the agent's camera view (the MJCF camera
`eye`), and, unless ``--no-grid-code``, the ground-truth grid code of the pose
(72 cells as a 6 x 12 grey image; what a ground-truth policy reads). Writes a
GIF (Pillow) or, for an ``.mp4`` path, an MP4 (needs ``imageio`` with
``imageio-ffmpeg``).

The pictures are `eden_jax.envs.frames` (its docstring says which OpenGL
backend MuJoCo needs where). On the physics tier the robot
is drawn as the scene's agent sphere at the robot's pose. A run on procedural
layouts draws its test episodes (held-out layouts), each on its own layout, without
OpenGL (`frames.LayoutFrameRenderer`: the top view rasterized, the camera view cast).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import numpy as np

from eden_jax.envs.frames import FrameRenderer, RenderError  # noqa: F401 (RenderError: the CLI's, as before)


def episode_poses(run_dir: Path, episodes: int, seed: int = 0,
                  run_seed: int = 0) -> tuple[list[np.ndarray], list[bool], object]:
  """(poses [T_i, 3] per episode, success per episode, config) of the run's seed number `run_seed` (0 is the
  first of its --num-seeds), deterministic policy; `seed` draws the episodes' starts."""
  return episodes_of(run_dir, episodes, seed, run_seed)[:3]


def episodes_of(run_dir: Path, episodes: int, seed: int = 0, run_seed: int = 0):
  """`episode_poses`' (poses, successes, config) and (layouts, env): on procedural layouts each episode's layout
  (`procedural.Layout` of numpy arrays; the episodes of `evaluation.evaluation_env`, on held-out layouts) and the
  env that drew them; (None, None) in a fixed scene."""
  from eden_jax.evaluation import make_episode_runner
  from eden_jax.ppo.config import load_run_config
  from eden_jax.runs import RunError, load_run

  cfg = load_run_config(run_dir)
  if not 0 <= run_seed < cfg.ppo.num_seeds:
    raise RenderError(f"--run-seed {run_seed}: {run_dir} trained {cfg.ppo.num_seeds} seed(s), numbered 0 to "
                      f"{cfg.ppo.num_seeds - 1}")
  try:  # every seed the checkpoint holds (a template of fewer seeds does not restore), then the one asked for
    run = load_run(run_dir)
  except RunError as e:
    raise RenderError(str(e)) from None
  trainer, state = run.trainer, run.state
  params, normalizer = run.seed_params(run_seed)
  enc = jax.tree.map(lambda x: x[run_seed], state.encoder.params) if trainer.online is not None else None
  runner = make_episode_runner(trainer, episodes, num_trajectories=episodes,
                               reader=trainer.online)
  raw = jax.device_get(runner(params, normalizer, jax.random.PRNGKey(seed), enc))
  poses, oks = [], []
  for j in range(episodes):
    alive = raw["alive"][:, j] > 0
    poses.append(np.asarray(raw["trajectory"][: int(alive.sum()) + 1, j]))
    oks.append(bool(raw["success"][j] > 0))
  if "layouts" not in raw:
    return poses, oks, cfg, None, None
  layouts = [jax.tree.map(lambda x, j=j: np.asarray(x[j]), raw["layouts"]) for j in range(episodes)]
  return poses, oks, cfg, layouts, trainer.env.unwrapped


def render_frames(scene, poses: list[np.ndarray], size: int = 240, grid_code: bool = True, every: int = 1,
                  cells=None) -> list[np.ndarray]:
  """RGB frames [size, k * size, 3]: top view | agent's view | grid code, one per `every` steps."""
  panels = ("top", "eye", "grid_code") if grid_code and cells is not None else ("top", "eye")
  with FrameRenderer(scene, size, panels, cells) as r:
    return [r.frame(pose) for ep in poses for pose in ep[::every]]


def render_layout_frames(env, layouts: list, poses: list[np.ndarray], size: int = 240, grid_code: bool = True,
                         every: int = 1) -> list[np.ndarray]:
  """`render_frames` on procedural layouts: each episode drawn on its own layout (`LayoutFrameRenderer`)."""
  from eden_jax.envs.frames import LayoutFrameRenderer

  r = LayoutFrameRenderer(env, size, ("top", "eye", "grid_code") if grid_code else ("top", "eye"))
  return [r.frame(pose, layout) for ep, layout in zip(poses, layouts, strict=True) for pose in ep[::every]]


def write_video(frames: list[np.ndarray], path: Path, fps: int) -> Path:
  """GIF (Pillow) or MP4 (imageio + imageio-ffmpeg) by the path's suffix."""
  path.parent.mkdir(parents=True, exist_ok=True)
  if path.suffix == ".mp4":
    try:
      import imageio.v2 as imageio
    except ImportError:
      raise RenderError("an .mp4 needs imageio and imageio-ffmpeg (pip install imageio imageio-ffmpeg); "
                        "or write a .gif") from None
    imageio.mimwrite(path, frames, fps=fps)
  elif path.suffix == ".gif":
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
  else:
    raise RenderError(f"video path {path} must end in .gif or .mp4")
  return path


def main(argv: list[str] | None = None) -> int:
  from eden_jax import gridcode
  from eden_jax.encoder.store import EncoderCheckpointError
  from eden_jax.ppo.config import ConfigError
  from eden_jax.scenes import load_scene

  p = argparse.ArgumentParser(prog="python -m eden_jax.render", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("run_dir", type=Path)
  p.add_argument("--episodes", type=int, default=2)
  p.add_argument("--out", type=Path, default=None, help="video file, .gif or .mp4 (default: RUN_DIR/episodes.gif)")
  p.add_argument("--size", type=int, default=240, help="pixels per panel side")
  p.add_argument("--fps", type=int, default=20)
  p.add_argument("--every", type=int, default=2, help="draw every n-th step")
  p.add_argument("--no-grid-code", action="store_true", help="leave out the grid-code panel")
  p.add_argument("--seed", type=int, default=0, help="seed of the episodes' starts")
  p.add_argument("--run-seed", type=int, default=0,
                 help="which of the run's --num-seeds policies to drive (0: the first)")
  args = p.parse_args(argv)
  out = args.out or args.run_dir / "episodes.gif"
  try:
    if args.episodes <= 0 or args.size <= 0 or args.fps <= 0 or args.every <= 0:
      raise ConfigError("--episodes, --size, --fps and --every must be positive")
    if out.suffix not in (".gif", ".mp4"):
      raise ConfigError(f"--out {out} must end in .gif or .mp4")
    poses, oks, cfg, layouts, env = episodes_of(args.run_dir, args.episodes, args.seed, args.run_seed)
    if layouts is not None:  # procedural: each episode on its own (held-out) layout
      frames = render_layout_frames(env, layouts, poses, args.size, not args.no_grid_code, args.every)
    else:
      scene = load_scene(cfg.env.scene)
      cells = gridcode.make_grid_cells(gridcode.GridCodeConfig(max_spacing=scene.grid_max_spacing))  # the env's
      frames = render_frames(scene, poses, args.size, not args.no_grid_code, args.every, cells)
    write_video(frames, out, args.fps)
  except (ConfigError, EncoderCheckpointError, RenderError) as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  print(f"wrote {out}: {len(frames)} frames of {len(poses)} episodes (success {', '.join(map(str, oks))})")
  return 0


if __name__ == "__main__":
  sys.exit(main())
