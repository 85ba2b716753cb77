"""The CPU a result was measured on, for the records that name their machine (benchmarks, a run's devices.jsonl).

A CPU figure (env steps/s, a smoke's seconds) means little without the processor: the same "2-core CPU" VM has
been an Intel Xeon one day and an AMD EPYC the next. Files and platform calls only: no JAX here.
"""

from __future__ import annotations

import platform
from pathlib import Path

CPUINFO = Path("/proc/cpuinfo")


def cpu_model(cpuinfo: str | None = None) -> str | None:
  """The processor's model name: Linux's first `model name` line of /proc/cpuinfo (or of the text `cpuinfo`),
  elsewhere `platform.processor()`; None where neither says."""
  if cpuinfo is None and CPUINFO.is_file():
    cpuinfo = CPUINFO.read_text(errors="replace")
  for line in (cpuinfo or "").splitlines():
    key, sep, value = line.partition(":")
    if sep and key.strip() == "model name" and value.strip():
      return " ".join(value.split())
  return platform.processor() or None
