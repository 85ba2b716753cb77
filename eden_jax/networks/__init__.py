"""Flax networks: the actor-critic policy and the grid-cell encoder."""

from eden_jax import _mjx  # noqa: F401 (mjx without its Warp notes, before brax imports it)

from eden_jax.networks.actor_critic import ActorCritic, make_actor_critic
from eden_jax.networks.grid_encoder import GAZEBO_ENCODER, MINIWORLD_ENCODER, EncoderConfig, GridEncoder

__all__ = ["ActorCritic", "EncoderConfig", "GAZEBO_ENCODER", "GridEncoder", "MINIWORLD_ENCODER", "make_actor_critic"]
