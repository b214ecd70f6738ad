# SPDX-License-Identifier: Apache-2.0
"""The GIL is released while an operator runs: two operators started from two
Python threads run at the same time.

Each operator run is timed inside the module where the GIL is released
(dropletfx.last_run(): time.monotonic() when run_operator starts and ends).
With the GIL released the two intervals overlap; the control run, with the
module told to hold the GIL (the test hook _set_release_gil), shows that the
same measurement finds them one after the other, so the test can fail.
Speed is not asserted: only the order of events."""

import threading
import time

import numpy as np


def run_two(dfx):
    photo = dfx.Image(np.zeros((768, 1536, 3), np.float32))
    barrier = threading.Barrier(2)
    runs = [None, None]

    def work(k):
        barrier.wait()
        # One thread each, so the two runs share the machine's cores fairly.
        dfx.proxy(photo, shape="sphere", radius=500 + 10 * k, depth=1.0, nthreads=1)
        runs[k] = dfx.last_run()

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.monotonic() - t0
    a, b = runs
    overlap = min(a.finished, b.finished) - max(a.started, b.started)
    durations = (a.finished - a.started, b.finished - b.started)
    print("two proxy runs: %.3f s and %.3f s, overlapping %.3f s, wall %.3f s"
          % (durations[0], durations[1], overlap, wall))
    return overlap, durations


def test_two_operators_in_two_threads_overlap(dfx):
    overlap, durations = run_two(dfx)
    assert min(durations) > 0
    assert overlap > 0, "the runs did not overlap: the GIL was held"


def test_control_holding_the_gil_serialises_them(dfx):
    from dropletfx import _dropletfx
    _dropletfx._set_release_gil(False)
    try:
        overlap, _ = run_two(dfx)
    finally:
        _dropletfx._set_release_gil(True)
    assert overlap <= 0


def test_progress_is_called_back_from_the_running_operator(dfx):
    # The progress callback runs Python while the operator holds no GIL: it
    # takes the GIL for each call, from whichever thread reports.
    photo = dfx.Image(np.zeros((200, 300, 3), np.float32))
    fractions = []
    dfx.proxy(photo, shape="sphere", radius=80, nthreads=2, progress=fractions.append)
    assert fractions and fractions[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in fractions)

    def fails(fraction):
        raise ValueError("stop at %g" % fraction)

    try:
        dfx.proxy(photo, shape="sphere", radius=80, progress=fails)
    except ValueError as e:
        assert "stop at" in str(e)
    else:
        raise AssertionError("the callback's exception was lost")
