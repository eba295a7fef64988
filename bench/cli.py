"""``shared-attention bench NAME [options]``: every benchmark, by name (``BENCHES``)."""

from __future__ import annotations

import importlib
import sys

#: name -> module whose ``main(argv) -> int`` runs that benchmark.
BENCHES: dict[str, str] = {
    "runtime": "shared_attention.bench.runtime",
    "geo": "shared_attention.bench.geo",
    "viman": "shared_attention.bench.viman",
    "mocap": "shared_attention.bench.mocap",
    "head_ctrl": "shared_attention.bench.head_ctrl",
    "sim_camera": "shared_attention.bench.sim_camera",
    "ros2": "shared_attention.bench.ros2",
    "clock": "shared_attention.bench.clock",
    "follow_path": "shared_attention.bench.follow_path",
    "placement": "shared_attention.bench.placement",
    "guard": "shared_attention.bench.guard",
    "cpu_share": "shared_attention.bench.cpu_share",
    "sim_timeline": "shared_attention.bench.sim_timeline",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in BENCHES:
        print(f"usage: shared-attention bench {{{','.join(BENCHES)}}} [options]", file=sys.stderr)
        return 2
    return int(importlib.import_module(BENCHES[argv[0]]).main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
