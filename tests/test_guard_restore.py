"""A guarded run that a signal stopped gives the process its own signal handlers back."""
import os
import signal

import pytest

from orchestrator.errors import Terminated
from orchestrator.guard import RunGuard


def _handler(signum, frame):
    raise AssertionError("the test's own handler")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_handlers_are_restored_after_a_stop_signal(signum):
    old = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        guard = RunGuard(lambda: 0, lambda: "test", lambda message, code: None, step_timeout=60.0)
        with pytest.raises((Terminated, KeyboardInterrupt)):
            with guard:
                os.kill(os.getpid(), signum)
                for _ in range(1000):  # the handler runs between bytecodes
                    pass
        assert guard.signum == signum
        for s in old:
            assert signal.getsignal(s) is _handler, signal.Signals(s).name
    finally:
        for s, h in old.items():
            signal.signal(s, h)
