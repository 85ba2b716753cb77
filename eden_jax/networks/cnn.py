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

Two ways to run it faster on a GPU, neither changing the parameters (names,
shapes, count, initial values):

- `dtype=bfloat16`: the convolutions and the projection compute in bfloat16
  (parameters, heads and the loss stay float32);
- `space_to_depth=True`: a convolution of kernel k and stride s (k a multiple
  of s) runs as a stride-1 convolution of kernel k/s on the input cut into
  s x s blocks stacked along the channels (and the kernel rearranged to match):
  the same sums in another order, so the same function to float tolerance, but
  well-shaped for the GPU (the 3-channel, stride-4 first layer becomes a
  48-channel, stride-1 one, and its backward pass needs no dilated convolution).

And one way to train it in reasonable time on a CPU: XLA:CPU (jax 0.10) computes
a convolution's kernel gradient far slower inside a loop body than outside one,
and PPO's epochs and minibatches are loops. So on the CPU (`kernel_grad="auto"`)
the kernel gradient is taken as one matrix product of the input's patches with
the output's gradient (`conv_with_patch_kernel_grad`): the same sum, and no
convolution in the backward pass but the input gradient's, which loops do not
slow. The forward pass is XLA's convolution either way. On the 2-core CPU,
`python -m eden_jax.bench train --preset budget --scene office_open --modality
image --epochs 1` trains 29 env steps/s with `--cnn-kernel-grad xla` and 196
with the patches (`experiments/results/bench_train_budget_office_open_image_*`).
"""

from __future__ import annotations

import functools

import flax.linen as nn
import jax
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


def _space_to_depth(x: jnp.ndarray, s: int) -> jnp.ndarray:
  """[N, H, W, C] with H, W multiples of s -> [N, H/s, W/s, s*s*C] (block row, block column, channel order)."""
  n, h, w, c = x.shape
  x = x.reshape(n, h // s, s, w // s, s, c).transpose(0, 1, 3, 2, 4, 5)
  return x.reshape(n, h // s, w // s, s * s * c)


def _kernel_to_depth(kernel: jnp.ndarray, s: int) -> jnp.ndarray:
  """Kernel [k, k, C, F] -> [k/s, k/s, s*s*C, F] matching `_space_to_depth`."""
  k, _, c, f = kernel.shape
  m = k // s
  kernel = kernel.reshape(m, s, m, s, c, f).transpose(0, 2, 1, 3, 4, 5)
  return kernel.reshape(m, m, s * s * c, f)


DIMENSIONS = ("NHWC", "HWIO", "NHWC")
KERNEL_GRADS = ("auto", "xla", "patches")  # `Conv.kernel_grad`


def _conv(x: jnp.ndarray, kernel: jnp.ndarray, stride: int) -> jnp.ndarray:
  return jax.lax.conv_general_dilated(x, kernel, (stride, stride), "VALID", dimension_numbers=DIMENSIONS)


@functools.partial(jax.custom_vjp, nondiff_argnums=(2,))
def conv_with_patch_kernel_grad(x: jnp.ndarray, kernel: jnp.ndarray, stride: int) -> jnp.ndarray:
  """`_conv`, whose kernel gradient is patches(x)^T @ dy instead of XLA's backward-filter convolution."""
  return _conv(x, kernel, stride)


def _patch_grad_fwd(x, kernel, stride):
  return _conv(x, kernel, stride), (x, kernel)


def _patch_grad_bwd(stride, res, dy):
  x, kernel = res
  k, _, c, f = kernel.shape
  dx = jax.vjp(lambda x_: _conv(x_, kernel, stride), x)[1](dy)[0]
  # [N, H', W', C*k*k], features ordered channel first, then kernel row and column.
  patches = jax.lax.conv_general_dilated_patches(x, (k, k), (stride, stride), "VALID", dimension_numbers=DIMENSIONS)
  dk = jnp.einsum("nhwp,nhwf->pf", patches, dy, preferred_element_type=jnp.float32)
  return dx, dk.reshape(c, k, k, f).transpose(1, 2, 0, 3).astype(kernel.dtype)


conv_with_patch_kernel_grad.defvjp(_patch_grad_fwd, _patch_grad_bwd)


class Conv(nn.Module):
  """VALID convolution with bias, parameters as flax's nn.Conv names them (kernel [k, k, C, F], bias [F])."""

  features: int
  kernel: int
  stride: int
  space_to_depth: bool = False
  dtype: jnp.dtype = jnp.float32
  kernel_grad: str = "auto"
  """"xla": XLA's backward-filter convolution; "patches": `conv_with_patch_kernel_grad`; "auto": patches on a
  CPU, XLA's elsewhere (module docstring)."""

  @nn.compact
  def __call__(self, x):
    if self.kernel_grad not in KERNEL_GRADS:
      raise ValueError(f"unknown kernel_grad {self.kernel_grad!r}; choose {', '.join(KERNEL_GRADS)}")
    k, s = self.kernel, self.stride
    kernel = self.param("kernel", nn.initializers.orthogonal(np.sqrt(2)), (k, k, x.shape[-1], self.features))
    bias = self.param("bias", nn.initializers.zeros, (self.features,))
    x, kernel = x.astype(self.dtype), kernel.astype(self.dtype)
    if self.space_to_depth and s > 1 and k % s == 0:
      out_h, out_w = (x.shape[1] - k) // s + 1, (x.shape[2] - k) // s + 1
      # The rows the output reads: (out - 1) s + k, a multiple of s; the rest is never read.
      x = _space_to_depth(x[:, :(out_h - 1) * s + k, :(out_w - 1) * s + k], s)
      kernel, s = _kernel_to_depth(kernel, s), 1
    patches = self.kernel_grad == "patches" or (self.kernel_grad == "auto" and jax.default_backend() == "cpu")
    y = conv_with_patch_kernel_grad(x, kernel, s) if patches else _conv(x, kernel, s)
    return y + bias.astype(self.dtype)


class ImageActorCritic(nn.Module):
  """{'image': uint8 [..., H, W, 3], 'vector': [..., V]} -> (distribution parameters, value)."""

  action_size: int
  dtype: jnp.dtype = jnp.float32
  """Compute dtype of the convolutions and the projection."""
  space_to_depth: bool = False
  """Strided convolutions as stride-1 ones on space-to-depth blocks (module docstring)."""
  kernel_grad: str = "auto"
  """How the convolutions' kernel gradients are computed (`Conv.kernel_grad`)."""

  @nn.compact
  def __call__(self, obs: dict) -> tuple[jnp.ndarray, jnp.ndarray]:
    img = obs["image"]
    batch = img.shape[:-3]
    x = img.reshape((-1,) + img.shape[-3:]).astype(self.dtype) / 255.0
    for i, (feat, k, s) in enumerate(CONVS):
      x = nn.relu(Conv(feat, k, s, self.space_to_depth, self.dtype, self.kernel_grad, name=f"conv_{i}")(x))
    x = x.reshape(x.shape[0], -1)
    x = nn.relu(nn.Dense(PROJECTION, kernel_init=nn.initializers.orthogonal(np.sqrt(2)), dtype=self.dtype,
                         name="projection")(x))
    x = x.reshape(batch + (PROJECTION,)).astype(jnp.float32)
    x = jnp.concatenate([x, obs["vector"]], axis=-1)
    logits = nn.Dense(2 * self.action_size, kernel_init=nn.initializers.orthogonal(0.01), name="actor")(x)
    value = nn.Dense(1, kernel_init=nn.initializers.orthogonal(1.0), name="critic")(x)
    return logits, value[..., 0]
