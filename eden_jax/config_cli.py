"""A command line from a frozen config dataclass: one option per field, help from its docstring.

Fields are documented the way PEP 257 "attribute docstrings" are: a string
literal right after the field. Those strings become `--help`. Every option
defaults to "not given" (None), so a caller can tell explicit options apart
from preset values.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
import types
import typing


def field_docs(cls) -> dict[str, str]:
  """{field name: its docstring} for a dataclass written with attribute docstrings."""
  docs: dict[str, str] = {}
  for klass in reversed(cls.__mro__):
    if not dataclasses.is_dataclass(klass):
      continue
    tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    for node, nxt in zip(body, body[1:]):
      if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
          and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
        docs[node.target.id] = " ".join(nxt.value.value.split())
  return docs


def _base(tp):
  """(scalar type, is_tuple) of a field annotation like int, float | None, tuple[int, ...]."""
  origin = typing.get_origin(tp)
  if origin in (typing.Union, types.UnionType):
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return _base(args[0])
  if origin is tuple:
    return typing.get_args(tp)[0], True
  return tp, False


def options(cls) -> list[tuple[str, object, str]]:
  """(name, annotation, doc) of each option of `cls`: its fields, or for a config tree (a class with
  `flat_fields()`, e.g. `TrainConfig`) its flat names."""
  if hasattr(cls, "flat_fields"):
    return [(f.name, f.type, f.doc) for f in cls.flat_fields()]
  docs, hints = field_docs(cls), typing.get_type_hints(cls)
  return [(f.name, hints[f.name], docs.get(f.name, "")) for f in dataclasses.fields(cls)]


def add_fields(parser: argparse.ArgumentParser, cls, skip: tuple[str, ...] = ()) -> None:
  """Adds `--field-name` for every option of `cls` (defaults: None = not given); a config tree's options come
  in one group per section (its `SECTION_TITLES`)."""
  titles = getattr(cls, "SECTION_TITLES", None)
  groups: dict = {}
  sections = {f.name: f.section for f in cls.flat_fields()} if titles else {}
  for name, annotation, help_ in options(cls):
    if name in skip:
      continue
    target = parser
    if titles:
      title = titles[sections[name]]
      target = groups.get(title) or groups.setdefault(title, parser.add_argument_group(title))
    flag = "--" + name.replace("_", "-")
    tp, is_tuple = _base(annotation)
    if tp is bool:
      target.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=help_)
    elif is_tuple:
      target.add_argument(flag, type=tp, nargs="+", default=None, metavar=name.upper(), help=help_)
    else:
      target.add_argument(flag, type=tp, default=None, metavar=name.upper(), help=help_)


def given(args: argparse.Namespace, cls) -> dict:
  """The options of `cls` given explicitly on the command line, tuples as tuples."""
  out = {}
  for name, _, _ in options(cls):
    v = getattr(args, name, None)
    if v is not None:
      out[name] = tuple(v) if isinstance(v, list) else v
  return out


def parse_fields(cls, flags: list[str] | tuple[str, ...], prog: str = "--train-args") -> dict:
  """The fields of `cls` that a list of its flags gives (an experiment script's pass-through options, e.g.
  ``["--num-envs", "64", "--lidar"]`` -> ``{"num_envs": 64, "lidar": True}``); a bad flag exits as argparse does."""
  p = argparse.ArgumentParser(prog=prog, add_help=False)
  add_fields(p, cls)
  return given(p.parse_args(list(flags)), cls)


def add_compile_cache(parser: argparse.ArgumentParser) -> None:
  """--compile-cache DIR / --no-compile-cache: jax's persistent compilation cache, on by default for the CLIs."""
  parser.add_argument("--compile-cache", metavar="DIR", default=None,
                      help="jax's persistent compilation cache: a program compiled once loads from here in later "
                           "processes (default: $JAX_COMPILATION_CACHE_DIR, else ~/.cache/eden_jax/xla)")
  parser.add_argument("--no-compile-cache", action="store_true", help="compile every program afresh")


def use_compile_cache(args: argparse.Namespace) -> str | None:
  """Points jax at the cache `add_compile_cache`'s flags name (before anything compiles); the folder, or None."""
  import os
  from pathlib import Path

  if args.no_compile_cache:
    import jax

    jax.config.update("jax_enable_compilation_cache", False)  # also against $JAX_COMPILATION_CACHE_DIR
    return None
  path = (args.compile_cache or os.environ.get("JAX_COMPILATION_CACHE_DIR")
          or str(Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "eden_jax" / "xla"))
  import jax

  jax.config.update("jax_compilation_cache_dir", path)
  # Every program, not only those that took jax's default of 1 s to compile: on a fast machine a program near that
  # line is cached by one process and not by the next, so a warm start would still compile it.
  jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
  return path
