#!/usr/bin/env bash
# Superseded by scripts/gpu_session7.sh, which has every mode of this script (full, phase,
# cluster, cluster1, bench) and session 6's (grid, final, onset); kept so that the commands
# quoted in docs/ from sessions 3-5 still run.
exec bash "$(dirname "$0")/gpu_session7.sh" "$@"
