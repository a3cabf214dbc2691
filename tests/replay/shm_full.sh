#!/usr/bin/env bash
# A full /dev/shm (issue 48): in a private mount namespace, /dev/shm is a 64 KiB tmpfs filled to
# the last byte; the learner's batch client cannot make its shared-memory segment and every
# batch comes over the bus (replay_unit_test ReplayShm.AFullDevShmMeansTheBusNotASigbus). With a
# sparse segment (ftruncate) the replay's first write into a slot would die of SIGBUS instead.
set -euo pipefail
B=${LANE_BIN:?}
if [ "${LANE_IN_MOUNTNS:-}" != 1 ]; then exec unshare -m --propagation private env LANE_IN_MOUNTNS=1 "$0" "$@"; fi
mount -t tmpfs -o size=64k tmpfs /dev/shm
dd if=/dev/zero of=/dev/shm/fill bs=4k 2>/dev/null || true  # until ENOSPC
[ "$(df --output=avail /dev/shm | tail -1 | tr -d ' ')" = 0 ] || { echo "SHM FULL FAIL: /dev/shm not full" >&2; exit 1; }
LANE_TINY_SHM=1 exec "$B/replay_unit_test" --gtest_filter='ReplayShm.AFullDevShmMeansTheBusNotASigbus'
