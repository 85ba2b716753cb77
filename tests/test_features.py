"""The image-feature extractor interface (the paper's DINO path) and the `visual` sensor."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.envs import SensorConfig, make_env
from eden_jax.envs import visual_features as features
from eden_jax.ppo.config import ConfigError, preset, validate


def test_random_patches_is_a_patch_projection_averaged_over_quadrants():
  ex = features.random_patches()
  assert ex.size == 384
  img = np.random.default_rng(0).integers(0, 256, (96, 96, 3), dtype=np.uint8)
  out = np.asarray(ex(jnp.asarray(img)))
  # Hand evaluation: the same seeded projection applied patch by patch in a Python loop.
  w = np.random.default_rng(0).standard_normal((192, 96)) / np.sqrt(192)
  x = img.astype(np.float64) / 255.0 - 0.5
  acc = np.zeros((2, 2, 96))
  for i in range(12):
    for j in range(12):
      acc[i // 6, j // 6] += np.maximum(x[8 * i:8 * i + 8, 8 * j:8 * j + 8].reshape(-1) @ w, 0) / 36
  np.testing.assert_allclose(out, acc.reshape(-1), rtol=1e-4, atol=1e-5)
  # Batched and jitted: the same per image.
  batch = jnp.stack([jnp.asarray(img), jnp.zeros_like(jnp.asarray(img))])
  np.testing.assert_allclose(np.asarray(jax.jit(ex)(batch))[0], out, rtol=1e-5, atol=1e-6)


def test_visual_sensor_reads_the_camera_through_a_registered_extractor():
  # A user's extractor (e.g. DINOv2 with converted weights) is a factory registered under a name.
  features.register("mean_rgb", lambda: features.Extractor("mean_rgb", 3, lambda im: im.mean(axis=(-3, -2)) / 255))
  env = make_env("office_open", extra_sensors=("visual",), auto_reset=False,
                 sensors=SensorConfig(visual_extractor="mean_rgb"))
  pose = jnp.array([6.0, 6.5, np.pi / 2])
  expect = np.asarray(env.sensors.image(pose)).mean(axis=(0, 1)) / 255
  np.testing.assert_allclose(np.asarray(env.sensors.visual(pose)), expect, rtol=1e-5)
  assert env.sensors.size("visual") == 3


def test_unknown_extractor_is_a_clear_error():
  with pytest.raises(ValueError, match="unknown image-feature extractor 'dinov2'.*DINOv2 is not shipped"):
    make_env("office_open", extra_sensors=("visual",), sensors=SensorConfig(visual_extractor="dinov2"))
  cfg = preset("fast", "cpu", scene="office_open", encoder="online", encoder_input="visual",
               visual_extractor="dinov2", physics=False)
  with pytest.raises(ConfigError, match="unknown image-feature extractor 'dinov2'"):
    validate(cfg)
