"""Event-log helpers shared by the tests (not a test module)."""

import numpy as np


def without_marginal_slips(ev, shortest=1e-9):
    """The log without slips shorter than ``shortest`` (s).

    Sphere 2 oscillates in stick with an amplitude right at the cap late in
    this run: at rtol 1e-12 it slips for 0.5 ns at t = 2.245 ms (|s| exceeds
    s_max by ~1e-12 of it), at rtol <= 1e-10 it does not.  Whether such a
    marginal slip shows depends on resolving |s| - s_max at that level.
    """
    keep = np.ones(ev.size, bool)
    for i in np.unique(ev["index"]):
        k = np.flatnonzero(ev["index"] == i)
        for a, b in zip(k[:-1], k[1:]):
            if ev["from_mode"][a] == 0 and ev["t"][b] - ev["t"][a] < shortest:
                keep[[a, b]] = False
    return ev[keep]
