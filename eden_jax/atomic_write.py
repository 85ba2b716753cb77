"""`write_atomic`: how every file of a run directory that is replaced whole is written (config.json, eval.json, the
logs when a resume rewrites them, an encoder's encoder.json).

The text goes into a file beside the target, which is then renamed over it (`os.replace`, atomic on POSIX
filesystems): a process killed mid-write leaves the old file, or none, never half of the new one."""

from __future__ import annotations

import os
from pathlib import Path


def write_atomic(path: str | Path, text: str) -> None:
  """Replace the file `path` with `text`, whole or not at all."""
  path = Path(path)
  tmp = path.with_name(path.name + ".tmp")
  tmp.write_text(text)
  os.replace(tmp, path)
