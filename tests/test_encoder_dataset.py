"""Encoder datasets: what collection records, and clear errors for unusable files."""

import jax
import numpy as np
import pytest

from eden_jax import gridcode
from eden_jax.encoder.dataset import DatasetError, collect, load_dataset, save_dataset


@pytest.fixture(scope="module")
def windows():
  return collect("open_room", num_windows=20, length=60, key=jax.random.PRNGKey(0), max_steps=25, batch=20)


def test_collected_windows_hold_inputs_targets_and_episode_starts(windows):
  assert windows["inputs"].shape == (20, 60, 40) and windows["targets"].shape == (20, 60, 74)
  assert np.all(windows["starts"][:, 0] == 1)
  # Episodes are at most 25 steps long: at least two new starts per 60-step window.
  assert np.all(windows["starts"].sum(1) >= 3)
  # Targets are the ideal grid code of the recorded pose.
  cells = gridcode.make_grid_cells()
  g = np.asarray(gridcode.grid_code(windows["poses"][..., :2], cells))
  np.testing.assert_allclose(windows["targets"][..., :72], g, atol=1e-5)
  # Velocity is the last two inputs; landmarks were seen in a good share of steps.
  assert np.abs(windows["inputs"][..., 38:]).max() <= 1.0
  assert 0.2 < (windows["inputs"][..., :22].sum(-1) > 0).mean() <= 1.0


def test_roundtrip_and_bad_files(windows, tmp_path):
  path = save_dataset(tmp_path / "d.npz", {"random": windows}, "open_room")
  arrays, meta = load_dataset(path, "open_room")
  np.testing.assert_array_equal(arrays["inputs"], windows["inputs"])
  assert meta["sources"] == {"random": 20} and meta["length"] == 60
  with pytest.raises(DatasetError, match="does not exist"):
    load_dataset(tmp_path / "missing.npz", "open_room")
  with pytest.raises(DatasetError, match="collected in 'open_room', not in 'complex_room'"):
    load_dataset(path, "complex_room")
  cut = tmp_path / "cut.npz"
  cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
  with pytest.raises(DatasetError, match="cut.npz is truncated"):
    load_dataset(cut, "open_room")
