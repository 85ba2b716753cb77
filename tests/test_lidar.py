"""LiDAR sectors and noise against hand geometry."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import gridcode
from eden_jax.envs.sensors import SensorConfig, Sensors

GRID = gridcode.GridCodeConfig()


def test_sector_average_is_the_mean_over_its_rays(scenes):
  # Facing the open room's east wall squarely from D = 2 m: ray k of beam 0 at angle a_k meets it
  # at D / cos(a_k), a_k = ((k + 0.5) / n - 0.5) * 10 degrees; the beam reads their mean.
  scene = scenes["open_room"]
  xmax = scene.arena[2]
  pose = jnp.array([xmax - 2.0, 5.0, 0.0])
  n = 5
  s = Sensors(scene, GRID, SensorConfig(lidar_rays_per_beam=n))
  a = ((np.arange(n) + 0.5) / n - 0.5) * np.deg2rad(10.0)
  expected = np.mean(2.0 / np.cos(a)) / 5.0
  got = np.asarray(s.lidar(pose))
  np.testing.assert_allclose(got[0], expected, atol=1e-5)
  one = np.asarray(Sensors(scene, GRID, SensorConfig()).lidar(pose))
  np.testing.assert_allclose(one[0], 2.0 / 5.0, atol=1e-5)  # one ray per beam: straight ahead
  assert got[0] > one[0]  # the slanted rays are longer: the test can tell the two apart
  np.testing.assert_allclose(got[18], 1.0)  # behind: 8 m, every ray clipped at 5


def test_lidar_noise_has_the_configured_spread(scenes):
  scene = scenes["open_room"]
  pose = jnp.array([scene.arena[2] - 2.0, 5.0, 0.0])
  s = Sensors(scene, GRID, SensorConfig(lidar_noise=0.05))
  reads = jax.vmap(lambda k: s.lidar(pose, k))(jax.random.split(jax.random.PRNGKey(0), 2000))[:, 0] * 5.0
  assert abs(float(reads.mean()) - 2.0) < 0.005 and abs(float(reads.std()) - 0.05) < 0.005
  np.testing.assert_allclose(float(s.lidar(pose)[0]) * 5.0, 2.0, atol=1e-5)  # no key: no noise


def test_bad_lidar_settings_are_named(scenes):
  with pytest.raises(ValueError, match="rays per beam"):
    Sensors(scenes["open_room"], GRID, SensorConfig(lidar_rays_per_beam=0))


def test_lidar_options_need_lidar_in_the_training_config(tmp_path, capsys):
  from eden_jax import train

  assert train.main(["--lidar-noise", "0.1", "--run-dir", str(tmp_path / "r")]) == 2
  assert "with --lidar only" in capsys.readouterr().err
