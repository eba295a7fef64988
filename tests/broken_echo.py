"""An echo component whose code lacks its declared ``count`` activity: ``serve()`` must refuse it."""

from __future__ import annotations

from shared_attention.bench.echo import Echo


class EchoWithoutCount(Echo):
    act_count = None
