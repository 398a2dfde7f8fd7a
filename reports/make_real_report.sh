#!/usr/bin/env bash
# Rebuild reports/real/: the Intel Research Lab log and the people bag, imported and replayed
# with pafartna, fartna and grid.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pafart import carmen datasets/real/intel-lab-gfs-corrected/intel-corrected.log.gz \
  -o "$work/intel-lab.mcap" > /dev/null
pafart import rosbag datasets/real/leg-tracker-stationary-people-bag/demo_stationary_simple_environment.bag \
  -o "$work/people-bag.mcap" --static-pose 0,0,0 > /dev/null
bundles=()
for log in intel-lab people-bag; do
  for m in pafartna fartna grid; do
    pafart replay "$work/$log.mcap" -o "$work/$log-$m" --model "$m" > /dev/null
    bundles+=("$work/$log-$m")
  done
done
mkdir -p reports/real
pafart report "${bundles[@]}" -o reports/real/report.html --save-table reports/real/table.md
