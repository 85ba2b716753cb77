"""GracefulStop: the first SIGINT/SIGTERM only asks the loop to stop; the second raises; handlers come back."""

import os
import signal
import threading
import time

import pytest

from eden_jax.interrupt import GracefulStop


def _send(sig):
  os.kill(os.getpid(), sig)
  time.sleep(0.05)  # the handler runs in the main thread at its next bytecode


def test_first_signal_asks_to_stop_the_second_raises_and_the_handlers_come_back():
  before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
  with GracefulStop("the loop") as stop:
    assert not stop.requested
    _send(signal.SIGTERM)
    assert stop.requested and stop.signal_name == "SIGTERM"
    with pytest.raises(KeyboardInterrupt):
      _send(signal.SIGINT)
  assert {s: signal.getsignal(s) for s in before} == before
  with GracefulStop("the loop") as stop:
    _send(signal.SIGINT)
    assert stop.requested and stop.signal_name == "SIGINT"
  assert {s: signal.getsignal(s) for s in before} == before


def test_outside_the_main_thread_it_installs_nothing():
  seen = {}

  def worker():
    with GracefulStop("the loop") as stop:
      seen["handler"] = signal.getsignal(signal.SIGINT)
      seen["requested"] = stop.requested

  t = threading.Thread(target=worker)
  t.start()
  t.join()
  assert seen == {"handler": signal.getsignal(signal.SIGINT), "requested": False}
