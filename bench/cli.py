"""``shared-attention bench NAME [options]``: every benchmark, by name (``BENCHES``)."""

from __future__ import annotations

import importlib
import sys

#: name -> module whose ``main(argv) -> int`` runs that benchmark.
BENCHES: dict[str, str] = {
    "runtime": "bench.runtime",
    "geo": "bench.geo",
    "viman": "bench.viman",
    "mocap": "bench.mocap",
    "head_ctrl": "bench.head_ctrl",
    "sim_camera": "bench.sim_camera",
    "ros2": "bench.ros2",
    "clock": "bench.clock",
    "follow_path": "bench.follow_path",
    "placement": "bench.placement",
    "guard": "bench.guard",
    "cpu_share": "bench.cpu_share",
    "sim_timeline": "bench.sim_timeline",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in BENCHES:
        print(f"usage: shared-attention bench {{{','.join(BENCHES)}}} [options]", file=sys.stderr)
        return 2
    return int(importlib.import_module(BENCHES[argv[0]]).main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
