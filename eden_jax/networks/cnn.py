"""The paper's image policy: a convolutional extractor, a 256-unit projection, linear actor and critic heads.

Convolutions 32, 64, 64 with kernels 8, 4, 3 and strides 4, 2, 1 (VALID
padding, ReLU): a 96 x 96 x 3 image flattens to 8 x 8 x 64 = 4,096 features,
projected by a fully connected layer of 256 units with ReLU (paper, appendix
"Reinforcement Learning Policies"). The vector part of the observation
(velocity, LiDAR) joins the 256 features, and linear heads give the tanh-Gaussian's
parameters and the value, as SB3's CnnPolicy does (its default adds no hidden
layers after the extractor, which is what makes the paper's 4.29 MB).

Images arrive as uint8 and are scaled to [0, 1] here, so rollout buffers keep
them as uint8.
"""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp
import numpy as np

CONVS = ((32, 8, 4), (64, 4, 2), (64, 3, 1))  # (features, kernel, stride)
PROJECTION = 256


def conv_output_size(size: int) -> int:
  """Side of the last feature map for a square input of `size` pixels (<= 0: too small)."""
  for _, k, s in CONVS:
    size = (size - k) // s + 1 if size >= k else 0
  return size


def check_image_size(height: int, width: int) -> None:
  """ValueError naming the smallest size the convolutions take, for an image they cannot."""
  smallest = next(n for n in range(1, 200) if conv_output_size(n) >= 1)
  if min(height, width) < smallest:
    raise ValueError(f"the CNN policy needs images of at least {smallest} x {smallest} pixels (kernels 8/4/3, "
                     f"strides 4/2/1), got {height} x {width}")


class ImageActorCritic(nn.Module):
  """{'image': uint8 [..., H, W, 3], 'vector': [..., V]} -> (distribution parameters, value)."""

  action_size: int

  @nn.compact
  def __call__(self, obs: dict) -> tuple[jnp.ndarray, jnp.ndarray]:
    img = obs["image"]
    batch = img.shape[:-3]
    x = img.reshape((-1,) + img.shape[-3:]).astype(jnp.float32) / 255.0
    for i, (feat, k, s) in enumerate(CONVS):
      x = nn.relu(nn.Conv(feat, (k, k), strides=(s, s), padding="VALID",
                          kernel_init=nn.initializers.orthogonal(np.sqrt(2)), name=f"conv_{i}")(x))
    x = x.reshape(x.shape[0], -1)
    x = nn.relu(nn.Dense(PROJECTION, kernel_init=nn.initializers.orthogonal(np.sqrt(2)), name="projection")(x))
    x = x.reshape(batch + (PROJECTION,))
    x = jnp.concatenate([x, obs["vector"]], axis=-1)
    logits = nn.Dense(2 * self.action_size, kernel_init=nn.initializers.orthogonal(0.01), name="actor")(x)
    value = nn.Dense(1, kernel_init=nn.initializers.orthogonal(1.0), name="critic")(x)
    return logits, value[..., 0]
