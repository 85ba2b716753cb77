"""Where the test suite's XLA compiles go, test by test: a pytest plugin, and a summary of what it wrote.

    PYTHONPATH=tools .venv/bin/python -m pytest -p suite_compiles      # writes runs/suite_compiles/<worker>.json
    python tools/suite_compiles.py runs/suite_compiles                    # the summary

The suite spends much of its time in XLA (NOTES.md, "The test suite"). The plugin turns on `jax_log_compiles` and
counts, for every test, what jax logs as finished: "XLA compilation" of each jitted function (a load from the
persistent cache is logged so too, in a fraction of a second) and "tracing". Eager ops appear as the op's own
`jit(name)`, compiled once per process and shape. Subprocesses (the smokes, notebooks, the 4-device run) are not
counted. It is a measuring aid kept out of tests/: the logging it turns on slows the suite by a few per cent.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import re
import sys
from pathlib import Path

OUT = Path(os.environ.get("SUITE_COMPILES_DIR", "runs/suite_compiles"))
_FINISHED = re.compile(r"Finished (.*?) (?:of|for) (.*?) in ([\d.e-]+) sec")
_current = ["<collection>"]
_counts: dict = collections.defaultdict(lambda: collections.defaultdict(lambda: [0, 0.0]))


class _Recorder(logging.Handler):
  def emit(self, record):
    m = _FINISHED.search(record.getMessage())
    if m:
      entry = _counts[_current[0]][f"{m.group(1)}|{m.group(2)}"]
      entry[0] += 1
      entry[1] += float(m.group(3))


def pytest_configure(config):
  import jax

  jax.config.update("jax_log_compiles", True)
  logger = logging.getLogger("jax")
  logger.addHandler(_Recorder())
  logger.setLevel(logging.DEBUG)


def pytest_runtest_logstart(nodeid, location):
  _current[0] = nodeid


def pytest_unconfigure(config):
  OUT.mkdir(parents=True, exist_ok=True)
  worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
  (OUT / f"{worker}.json").write_text(json.dumps({t: dict(v) for t, v in _counts.items()}, indent=0) + "\n")


def summary(folder: Path, top: int = 15) -> str:
  """The compile seconds by kind, by program (above 0.5 s a compile on average) and by test file."""
  tests: dict = {}
  for path in sorted(folder.glob("*.json")):
    tests.update(json.loads(path.read_text()))
  kinds, programs, files = collections.Counter(), collections.Counter(), collections.Counter()
  calls = collections.Counter()
  for test, entries in tests.items():
    for key, (n, seconds) in entries.items():
      kind, name = key.split("|", 1)
      if kind.startswith("tracing "):  # jax logs "Finished tracing <fn> for jit"
        kind, name = "tracing", kind.removeprefix("tracing ")
      kinds[kind] += seconds
      if kind == "XLA compilation":
        files[test.split("::")[0]] += seconds
        if seconds / n > 0.5:
          programs[name] += seconds
          calls[name] += n
  lines = [f"{len(tests)} tests; seconds by kind:"] + [f"  {s:8.1f}  {k}" for k, s in kinds.most_common(top)]
  lines += ["programs (> 0.5 s a compile): seconds, compiles"]
  lines += [f"  {s:8.1f} {calls[k]:5d}  {k}" for k, s in programs.most_common(top)]
  lines += ["compile seconds by file"] + [f"  {s:8.1f}  {k}" for k, s in files.most_common(top)]
  return "\n".join(lines)


if __name__ == "__main__":
  if len(sys.argv) != 2 or not Path(sys.argv[1]).is_dir():
    print("\n".join(__doc__.strip().splitlines()[2:4]), file=sys.stderr)
    sys.exit(2)
  print(summary(Path(sys.argv[1])))
