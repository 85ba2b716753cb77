"""Stop a long loop at its next safe point on Ctrl-C or SIGTERM, not wherever the signal happens to land.

A KeyboardInterrupt raised inside a compiled training call leaves its donated input deleted and its output
unchecked, so the loop could only keep its last periodic checkpoint. Inside `GracefulStop` the first SIGINT or
SIGTERM (Ctrl-C; `timeout`; a batch scheduler's notice) only sets `requested`: the loop finishes the call in
flight, checkpoints it and stops. A second signal raises KeyboardInterrupt at once.

Signal handlers can only be installed from the main thread; elsewhere (a loop run from a worker thread) the
context does nothing and Ctrl-C raises KeyboardInterrupt as usual.
"""

from __future__ import annotations

import signal
import sys
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class GracefulStop:
  """Context manager: `requested` turns True at the first SIGINT/SIGTERM; `signal_name` says which."""

  def __init__(self, what: str):
    self.what = what
    self.requested = False
    self.signal_name: str | None = None
    self._previous: dict[int, object] = {}

  def __enter__(self) -> GracefulStop:
    if threading.current_thread() is threading.main_thread():
      for sig in SIGNALS:
        self._previous[sig] = signal.signal(sig, self._handle)
    return self

  def __exit__(self, *exc) -> None:
    self._restore()

  def _restore(self) -> None:
    for sig, handler in self._previous.items():
      signal.signal(sig, signal.SIG_DFL if handler is None else handler)  # None: one set outside Python
    self._previous = {}

  def _handle(self, signum, frame) -> None:
    if self.requested:  # the second signal: stop now
      self._restore()
      raise KeyboardInterrupt
    self.requested = True
    self.signal_name = signal.Signals(signum).name
    print(f"\n{self.signal_name}: stopping {self.what} after the call in flight and checkpointing it "
          "(send it again to stop at once, keeping only the last checkpoint)", file=sys.stderr, flush=True)
