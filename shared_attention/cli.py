"""The ``shared-attention`` command line.

shared-attention launch [SCENARIO] [--duration S] [--out DIR] [--record]
shared-attention ps [--json] [--run DIR]
shared-attention call COMPONENT SERVICE [ARGS...] [--run DIR] [--timeout S] [--no-wait]
shared-attention eval [SCENARIO...] [--seeds N] [--json FILE] [--faults]
shared-attention play RUN_DIR|SESSION.rrd [--speed X] [--viewer|--web]
shared-attention export SESSION.rrd --mcap OUT.mcap [--images-every N]
shared-attention merge RUN_DIR [--keep-parts]  (the recording of a run whose launcher died)
shared-attention soak [SCENARIO] --duration S [--json FILE]
shared-attention tags detect IMAGE... [options]
shared-attention mocap c3d FILE --markers A,B,C [--json OUT]
shared-attention bench {runtime,geo,viman,mocap,head_ctrl,sim_camera,ros2} [options]
shared-attention component NAME [options]      (one component in the foreground)
"""

from __future__ import annotations

import importlib
import sys

#: command -> the module whose ``main(argv) -> int`` runs it (imported only when used).
COMMANDS: dict[str, str] = {
    "launch": "shared_attention.evaluation.session",
    "ps": "shared_attention.runtime.cli",
    "call": "shared_attention.runtime.cli",
    "component": "shared_attention.runtime.cli",
    "eval": "shared_attention.evaluation.run",
    "play": "shared_attention.runtime.playback",
    "export": "shared_attention.modules.ros2.export",
    "merge": "shared_attention.runtime.recording",
    "soak": "shared_attention.evaluation.soak",
    "tags": "shared_attention.modules.viman.cli",
    "mocap": "shared_attention.modules.mocap_client.cli",
    "bench": "shared_attention.bench.cli",
}
#: commands whose module also reads the command's own name
WITH_NAME = {"ps", "call", "component"}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    cmd = argv[0]
    if cmd not in COMMANDS:
        print(f"unknown command {cmd!r}\n{__doc__}", file=sys.stderr)
        return 2
    run = importlib.import_module(COMMANDS[cmd]).main
    return int(run(argv if cmd in WITH_NAME else argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
