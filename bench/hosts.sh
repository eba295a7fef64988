#!/usr/bin/env bash
# The several-machines measurements (docs/HARDWARE.md), each part under the heavy-job lock:
#   bench/hosts.sh single OUT_DIR [BEFORE_TREE]   face_to_face on one host, for BEFORE_TREE (another
#                                                 checkout, to compare with) and for this tree
#   bench/hosts.sh hosts OUT_DIR                  eval --hosts 2, the three variants (root, netns)
set -uo pipefail
what="$1"; out="$2"; before="${3:-}"
here="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$out"
load() { echo "load $(cut -d' ' -f1-3 /proc/loadavg) at $(date -u +%T)"; }
case "$what" in
single)
    flock "${TMPDIR:-/tmp}/sa-heavy.lock" bash -c "
        $(declare -f load); load
        if [ -n '$before' ]; then
            cd '$before' && PYTHONPATH='$before' timeout 280 .venv/bin/shared-attention eval face_to_face \
                --out '$out/runs-before' --json '$out/before.json' --quiet | tail -3; load
        fi
        cd '$here' && PYTHONPATH='$here' timeout 280 .venv/bin/shared-attention eval face_to_face \
            --out '$out/runs-after' --json '$out/after.json' --quiet | tail -3; load"
    ;;
hosts)
    flock "${TMPDIR:-/tmp}/sa-heavy.lock" bash -c "
        $(declare -f load); load
        cd '$here' && PYTHONPATH='$here' timeout 590 .venv/bin/shared-attention eval face_to_face --hosts 2 \
            --link-delay-ms 5 --clock-offset-ms 250 --variants base,link_down,no_correction \
            --out '$out/runs-hosts' --json '$out/hosts.json'; load"
    ;;
*) echo "usage: $0 single|hosts OUT_DIR [BEFORE_TREE]" >&2; exit 2 ;;
esac
