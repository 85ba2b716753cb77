"""`ConfigError` and the checks every layer's config uses to validate itself.

Each layer owns its config (`eden_jax.envs.options.EnvOptions`, `eden_jax.networks.config.NetworkConfig`,
`eden_jax.encoder.config.OnlineEncoderConfig`, `eden_jax.ppo.config.PPOConfig` and `RunConfig`) and checks it in
its own `validate()`; the error names the field as its command-line flag, which is the field's name with dashes
(and the section's `FLAG_PREFIX`, e.g. ``encoder-``), so that the API and the CLI say the same thing.
"""

from __future__ import annotations

import dataclasses
import math


class ConfigError(ValueError):
  """A config that cannot run; the message says which field and why."""


def flag(section, name: str) -> str:
  """The command-line flag of field `name` of the config `section` (a dataclass or its instance), no dashes in
  front: ``num_envs`` -> ``num-envs``; the online encoder's ``mix`` -> ``encoder-mix``."""
  return flat_name(section, name).replace("_", "-")


def flat_name(section, name: str) -> str:
  """The field's name in the flat namespace of the command line and of `TrainConfig.from_flat`."""
  cls = section if isinstance(section, type) else type(section)
  for f in dataclasses.fields(cls):
    if f.name == name:
      return f.metadata.get("flag", getattr(cls, "FLAG_PREFIX", "") + name)
  raise KeyError(name)


def positive(section, *names: str) -> None:
  """Each named field of `section` must be > 0."""
  for name in names:
    v = getattr(section, name)
    if not v > 0:
      raise ConfigError(f"{flag(section, name)} must be positive, got {v}")


def at_least_zero(section, *names: str) -> None:
  """Each named field of `section` must be >= 0."""
  for name in names:
    v = getattr(section, name)
    if v < 0:
      raise ConfigError(f"{flag(section, name)} must be >= 0, got {v}")


def finite_number(section, *names: str) -> None:
  """Each named field of `section` must be a finite int or float (not a bool, not a string)."""
  for name in names:
    v = getattr(section, name)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
      raise ConfigError(f"{flag(section, name)} must be a number, got {v!r}")


def one_of(section, name: str, choices) -> None:
  """Field `name` of `section` must be one of `choices`."""
  v = getattr(section, name)
  if v not in choices:
    raise ConfigError(f"unknown {flag(section, name)} {v!r}; choose {' or '.join(map(str, choices))}")


def no_unknown(given, known, where: str, hint: str = "") -> None:
  """ConfigError naming the names of `given` that are not in `known` ("<where> has unknown fields [...]")."""
  unknown = sorted(set(given) - set(known))
  if unknown:
    raise ConfigError(f"{where} has unknown fields {unknown}{hint}")


def from_dict(cls, raw: dict, where: str):
  """`cls(**raw)` for a section read from JSON (lists become tuples); ConfigError naming unknown fields."""
  no_unknown(raw, {f.name for f in dataclasses.fields(cls)}, where)
  return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})
