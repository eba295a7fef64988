"""A component for the recording's tests: logs a counter to rerun at 100 Hz, nothing else."""

from __future__ import annotations

import rerun as rr
from shared_attention.interfaces.declaration import Component, Task
from shared_attention.runtime.component import ComponentShell

PROBE = Component(name="probe", doc="logs /probe/value at 100 Hz", tasks=(Task("log", 0.01),))


class Probe(ComponentShell):
    declaration = PROBE

    def setup(self) -> None:
        self.n = 0

    def task_log(self) -> None:
        self.log_time(self.clock.now_ns())
        self.rr.log("probe/value", rr.Scalars(float(self.n)))
        self.n += 1
