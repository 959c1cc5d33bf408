"""A signal whose exception a destructor or a C callback swallows is delivered again, so the verb
stops where its own code runs (a ride loading its compiled kernels when Ctrl-C came ran on to its
end: the callback inside llvmlite swallowed the KeyboardInterrupt)."""

import gc
import os
import signal
import sys
import time

import pytest

from forksim.cli._signals import FirstSignalRaises


class _SignalledInDestructor:
    """Its destructor receives SIGINT and runs Python code while the handler raises: the raise is
    swallowed there (printed as "Exception ignored" by default), as in a C callback."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):      # bytecode for the pending signal's handler to run in
            time.sleep(0.0001)


@pytest.fixture
def handler():
    h = FirstSignalRaises()
    old, old_hook = signal.signal(signal.SIGINT, h), sys.unraisablehook
    sys.unraisablehook = h.swallowed
    yield h
    h.closed = True
    sys.unraisablehook = old_hook
    signal.signal(signal.SIGINT, old)


def test_an_interrupt_a_destructor_swallowed_is_raised_again_in_the_verbs_code(handler, capfd):
    obj = _SignalledInDestructor()
    with pytest.raises(KeyboardInterrupt):
        del obj
        gc.collect()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:       # the verb's own work, going on
            time.sleep(0.001)
    assert handler.raised is not None and handler.pending is None
    assert "Exception ignored" not in capfd.readouterr().err       # kept quiet


def test_a_signal_after_the_first_raised_is_still_ignored(handler):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
    os.kill(os.getpid(), signal.SIGINT)            # a second Ctrl-C while the verb closes: dropped
    time.sleep(0.2)
