"""Scalar time series sent to rerun as columns: the components' plots at a tenth of the cost.

One ``rr.log(path, rr.Scalars(v))`` cost ~136 us on the 2-core machine (rerun's per-call Python
conversion), and the components log a few hundred a second (GEO's Watch of every element, per
person and cycle; the truth's; the tracker's residuals; the neck's joints): with three persons, GEO
alone spent 8 % of a core on them, on its assessment thread. ``ScalarColumns`` keeps each series'
(stamp, value) samples and the recording's flush thread sends them, one ``send_columns`` a series,
every ``SCALAR_FLUSH_S`` (~200 us for any number of rows). The recording holds the same values on
the same ``time`` timeline; a live viewer sees them up to ``SCALAR_FLUSH_S`` late.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import rerun as rr
from shared_attention.runtime.rerun_blueprint import TIMELINE

#: how often the recording's flush thread sends the series (runtime/recording.py): a send costs
#: about the same for any number of rows, so once a second sends the same rows in half the calls
#: (the flush thread took 0.2-0.6 % of a core per component at 0.5 s); a live plot runs 1 s behind
SCALAR_FLUSH_S = 1.0
#: between two series' sends the flusher sleeps this long: the GIL goes back to the component's
#: tasks between sends, never held for a whole flush
YIELD_S = 0.0002


class ScalarColumns:
    """Samples of scalar series (entity path -> stamps, values), sent as columns by ``flush``."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._series: dict[str, tuple[list[int], list[float]]] = {}
        self._lock = threading.Lock()
        self.sent = 0  # samples sent so far

    def add(self, path: str, stamp_ns: int, value: float | tuple[float, ...]) -> None:
        """One sample of the series at ``path`` at ``stamp_ns`` on the ``time`` timeline; a tuple:
        one row of several series at one entity (the same length each time), sent in one column."""
        if not self.enabled:
            return
        with self._lock:
            s = self._series.get(path)
            if s is None:
                s = self._series[path] = ([], [])
            s[0].append(int(stamp_ns))
            s[1].append(tuple(float(x) for x in value) if isinstance(value, tuple) else float(value))

    def pending(self) -> int:
        with self._lock:
            return sum(len(s[0]) for s in self._series.values())

    def flush(self, stream: rr.RecordingStream, yield_s: float = YIELD_S) -> int:
        """Send every series' samples to ``stream`` (one call a series); returns how many samples."""
        with self._lock:
            series, self._series = self._series, {}
        n = 0
        for path, (stamps, values) in series.items():
            stream.send_columns(
                path,
                indexes=[rr.TimeColumn(TIMELINE, timestamp=np.array(stamps, dtype="datetime64[ns]"))],
                columns=rr.Scalars.columns(scalars=np.array(values, dtype=float)),
            )
            n += len(stamps)
            if yield_s > 0:
                time.sleep(yield_s)
        self.sent += n
        return n
