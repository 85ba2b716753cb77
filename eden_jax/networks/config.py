"""`NetworkConfig`: the policy network of a training run (its section ``network``), validated here."""

from __future__ import annotations

import dataclasses

from eden_jax.config_checks import ConfigError, one_of

POLICIES = ("mlp", "recurrent")
CNN_DTYPES = ("float32", "bfloat16")


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
  """The policy family and its sizes; the CNN's settings apply to image observations."""

  policy: str = "mlp"
  """mlp: the paper's MiniWorld policy (an MLP of --hidden; the CNN for images); recurrent: its Gazebo policy
  (separate actor and critic, each 256, 256, 128 -> LSTM 128 -> 128, 64, tanh; PPO minibatches of whole env
  sequences, minibatch-size a multiple of rollout-length)."""
  hidden: tuple[int, ...] = (128, 128, 128, 64)
  """Widths of the shared MLP trunk."""
  cnn_dtype: str = "float32"
  """Compute dtype of the CNN's convolutions and projection (image modality): float32 or bfloat16; parameters,
  heads and losses stay float32."""
  cnn_space_to_depth: bool = False
  """Run the CNN's strided convolutions as stride-1 ones on space-to-depth blocks (image modality; the same
  function, other GPU kernels)."""
  cnn_kernel_grad: str = "auto"
  """How the CNN's kernel gradients are computed (image modality): xla (its backward-filter convolution),
  patches (one matrix product of input patches and output gradient), or auto: patches on a CPU, where XLA's
  is many times slower inside PPO's minibatch loop, xla elsewhere (eden_jax/networks/cnn.py)."""

  @property
  def cnn_customized(self) -> bool:
    """Any CNN setting away from its default."""
    d = NetworkConfig()
    return (self.cnn_dtype, self.cnn_space_to_depth, self.cnn_kernel_grad) != \
        (d.cnn_dtype, d.cnn_space_to_depth, d.cnn_kernel_grad)

  def validate(self, image_size: int | None = None) -> None:
    """ConfigError naming the field; `image_size`: the side of the images the CNN will read, if any."""
    from eden_jax.networks.cnn import KERNEL_GRADS, check_image_size

    one_of(self, "policy", POLICIES)
    if not self.hidden or any(h <= 0 for h in self.hidden):
      raise ConfigError(f"hidden widths must be positive, got {self.hidden}")
    one_of(self, "cnn_dtype", CNN_DTYPES)
    one_of(self, "cnn_kernel_grad", KERNEL_GRADS)
    if image_size is not None:
      try:
        check_image_size(image_size, image_size)
      except ValueError as e:
        raise ConfigError(f"image-size {image_size}: {e}") from None
