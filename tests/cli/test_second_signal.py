"""A second Ctrl-C whose KeyboardInterrupt lands in a finalizer (a weakref callback of a
Dask cluster's teardown, say) is swallowed there by Python, which prints "Exception
ignored ... Traceback" and goes on: the clone-alone CI run showed it once in
test_a_second_sigint_aborts_quietly_and_keeps_the_old_set.  The command's StopRequest now
remembers the second signal (`check_abort`, called before the write, so the old set stays)
and keeps that one swallowed KeyboardInterrupt off stderr; any other unraisable exception
is still reported."""
import signal
import sys

import pytest

from mps.cli.run import StopRequest


def test_a_second_signal_swallowed_by_a_finalizer_still_aborts_quietly(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    with StopRequest(10) as stop:
        stop._handle(signal.SIGINT, None)            # the first: stop at the next step

        class Finalized:
            def __del__(self):
                stop._handle(signal.SIGINT, None)    # the second, raised inside __del__

        obj = Finalized()
        del obj                                      # Python swallows the raise here
        assert seen == []                            # not printed as an error
        with pytest.raises(KeyboardInterrupt):
            stop.check_abort()                       # but acted on before the write
    assert sys.unraisablehook == seen.append         # the hook is given back


def test_other_unraisable_errors_are_still_reported(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    with StopRequest(10) as stop:
        stop._handle(signal.SIGINT, None)

        class Broken:
            def __del__(self):
                raise RuntimeError("a real bug in a finalizer")

        obj = Broken()
        del obj
        stop.check_abort()                           # one signal only: no abort
    assert len(seen) == 1 and seen[0].exc_type is RuntimeError
