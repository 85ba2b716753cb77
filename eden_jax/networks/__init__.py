"""Flax networks: the actor-critic policies (and, later, the grid-cell encoder)."""

from eden_jax.networks.actor_critic import ActorCritic, make_actor_critic

__all__ = ["ActorCritic", "make_actor_critic"]
