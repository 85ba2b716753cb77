"""Image-feature extractors: the paper's DINO path (image -> vector), applied to the ray-cast camera.

A part of the sensors (fixed functions of the image, nothing trained), so it lives with the envs: the env reads
an extractor by its registered name, and the layers above it (networks, encoder, ppo) never reach down past it.

The paper's Gazebo encoder reads 384-d DINOv2 features of the camera image.
DINOv2's weights are not shipped with eden_jax and nothing is downloaded at
run time, so the extractor is an interface: a name in a registry, mapped to a
factory that returns a pure, jittable function from uint8 images
[..., H, W, 3] to float32 vectors [..., size]. The `visual` sensor
(`eden_jax.envs.sensors`) renders the camera and applies the extractor named
by `SensorConfig.visual_extractor` inside the env step.

The default, ``random_patches``, works offline with no weights: a fixed
(seeded) random projection of each 8 x 8 patch to 96 channels, a ReLU, and an
average over the 2 x 2 quadrants of the image, 4 x 96 = 384 values; random
convolutional features keep colour and coarse layout, which is what the
encoder needs to tell objects and their bearing apart. It is a stand-in, not a
replacement for DINOv2's semantics.

Plugging in DINOv2 (or any model): convert its weights to a JAX pytree
yourself (e.g. from the official PyTorch checkpoint into a Flax ViT-S/14),
keep them on disk, and register a factory before building the env::

    from eden_jax.envs import visual_features as features

    def dinov2(size=384):
      params = load_my_converted_dinov2("dinov2_vits14.msgpack")
      def apply(images):  # uint8 [..., 96, 96, 3] -> [..., 384]: resize to 224 or 98, normalize, CLS token
        return my_vit.apply(params, preprocess(images))
      return features.Extractor("dinov2", size, apply)

    features.register("dinov2", dinov2)
    env = make_env("office_complex", extra_sensors=("visual",),
                   sensors=SensorConfig(visual_extractor="dinov2"))
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np


@dataclasses.dataclass(frozen=True)
class Extractor:
  """A named image -> vector function; `apply` is pure and jittable, its parameters closed over."""

  name: str
  size: int
  apply: Callable[[jax.Array], jax.Array]

  def __call__(self, images: jax.Array) -> jax.Array:
    out = self.apply(images)
    if out.shape[-1] != self.size:
      raise ValueError(f"image-feature extractor {self.name!r} returned {out.shape[-1]} features, not {self.size}")
    return out


def random_patches(size: int = 384, patch: int = 8, grid: int = 2, seed: int = 0) -> Extractor:
  """The offline default: fixed random patch projections, ReLU, averaged over a grid x grid of image cells."""
  cells = grid * grid
  if size % cells:
    raise ValueError(f"random_patches: size {size} must be a multiple of grid x grid = {cells}")
  channels = size // cells
  w = np.random.default_rng(seed).standard_normal((patch * patch * 3, channels)) / np.sqrt(patch * patch * 3)
  w = jnp.asarray(w, jnp.float32)

  def apply(images):
    h, wd = images.shape[-3], images.shape[-2]
    if h % (patch * grid) or wd % (patch * grid):
      raise ValueError(f"random_patches: image {h} x {wd} must divide into {grid} x {grid} cells of "
                       f"{patch} x {patch} patches")
    x = images.astype(jnp.float32) / 255.0 - 0.5
    lead = x.shape[:-3]
    ph, pw = h // patch, wd // patch
    x = x.reshape(*lead, ph, patch, pw, patch, 3)
    x = jnp.moveaxis(x, -4, -3).reshape(*lead, ph, pw, patch * patch * 3)  # [..., ph, pw, patch features]
    y = jax.nn.relu(x @ w)  # [..., ph, pw, channels]
    y = y.reshape(*lead, grid, ph // grid, grid, pw // grid, channels).mean(axis=(-4, -2))
    return y.reshape(*lead, size)

  return Extractor("random_patches", size, apply)


_REGISTRY: dict[str, Callable[[], Extractor]] = {"random_patches": random_patches}


def register(name: str, factory: Callable[[], Extractor]) -> None:
  """Makes `factory` (no arguments -> Extractor) available as SensorConfig.visual_extractor = name."""
  _REGISTRY[name] = factory


def make(name: str) -> Extractor:
  """The extractor registered as `name`; ValueError naming the registered ones otherwise."""
  if name not in _REGISTRY:
    raise ValueError(f"unknown image-feature extractor {name!r}; registered: {', '.join(sorted(_REGISTRY))} "
                     "(DINOv2 is not shipped: see eden_jax.envs.visual_features on registering it)")
  return _REGISTRY[name]()
