"""Videos of evaluation episodes (python -m eden_jax.render): frames, panels, formats, bad input."""

import numpy as np
import pytest

from eden_jax import render
from eden_jax.scenes import load_scene


@pytest.fixture(scope="module")
def run_dir(tiny_run):
  return tiny_run  # conftest's shared tiny run (2 seeds); the tests write only outside it


def _frames_or_skip(scene, poses, **kw):
  try:
    return render.render_frames(scene, poses, **kw)
  except render.RenderError as e:
    pytest.skip(f"no OpenGL backend here: {e}")


def test_frames_show_the_agent_where_the_pose_puts_it():
  scene = load_scene("open_room")
  poses = [np.array([[2.0, 2.0, 0.0], [8.0, 8.0, 1.0]])]
  frames = _frames_or_skip(scene, poses, size=64, grid_code=False)
  assert len(frames) == 2 and frames[0].shape == (64, 128, 3)
  top = [f[:, :64].astype(int) for f in frames]
  # The agent is the only red thing in the top view: its centroid moves from the lower left to the upper right
  # (image rows grow downwards, so y = 8 is near the top).
  centroids = []
  for t in top:
    red = (t[..., 0] > 120) & (t[..., 1] < 80) & (t[..., 2] < 80)
    assert red.sum() > 0
    ys, xs = np.nonzero(red)
    centroids.append((xs.mean(), ys.mean()))
  (x0, y0), (x1, y1) = centroids
  assert x0 < 32 < x1 and y1 < 32 < y0


def test_render_cli_writes_a_gif_and_names_bad_input(run_dir, tmp_path, capsys):
  out = tmp_path / "ep.gif"
  rc = render.main([str(run_dir), "--episodes", "1", "--size", "48", "--every", "3", "--out", str(out)])
  if rc == 2 and "OpenGL" in capsys.readouterr().err:
    pytest.skip("no OpenGL backend here")
  assert rc == 0
  from PIL import Image

  im = Image.open(out)
  assert im.size == (3 * 48, 48) and im.n_frames >= 1  # top view | agent's view | grid code
  assert render.main([str(run_dir), "--out", str(tmp_path / "ep.avi")]) == 2
  assert "must end in .gif or .mp4" in capsys.readouterr().err
  assert render.main([str(tmp_path / "no_run")]) == 2


def test_render_drives_the_seed_asked_for_of_a_run_of_several(run_dir, capsys):
  # The run trained 2 seeds (differently initialized policies): both restore, and from the same starts the two
  # drive different paths; a seed the run does not hold is named, not a traceback.
  first, _, _ = render.episode_poses(run_dir, 2, seed=3)
  again, _, _ = render.episode_poses(run_dir, 2, seed=3, run_seed=0)
  second, _, _ = render.episode_poses(run_dir, 2, seed=3, run_seed=1)
  assert all(np.array_equal(a, b) for a, b in zip(first, again))
  assert [p[0].tolist() for p in first] == [p[0].tolist() for p in second]  # the same starts
  assert any(a.shape != b.shape or not np.allclose(a, b) for a, b in zip(first, second))
  assert render.main([str(run_dir), "--run-seed", "2"]) == 2
  assert "trained 2 seed(s), numbered 0 to 1" in capsys.readouterr().err
