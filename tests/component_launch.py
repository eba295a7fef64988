"""One real component process for a test module, checked when it stops."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from shared_attention.runtime.client import Client
from shared_attention.runtime.launcher import Launch


def launched_component(
    name: str, run_dir: Path, extra_args: list[str] | None = None
) -> Iterator[tuple[Launch, Client]]:
    """Launch ``name`` alone (with ``extra_args``) and its rerun recording; after the tests: every
    process reaped, no traceback nor failed rerun logging in its log, and a session recording with content."""
    lc = Launch([name], run_dir, record_rrd=True, quiet=True, extra_args={name: list(extra_args or [])})
    try:
        lc.start(timeout_s=40)
        client = Client(lc.router)
        try:
            yield lc, client
        finally:
            client.close()
    finally:
        rrd = lc.stop()
        assert all(c.proc is None or c.proc.poll() is not None for c in lc.children.values())  # reaped
        log = (run_dir / "logs" / f"{name}.log").read_text()
        assert "rerun logging failed" not in log, log[-2000:]
        assert "Traceback" not in log, log[-3000:]
        assert rrd is not None and rrd.stat().st_size > 10_000
