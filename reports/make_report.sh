#!/usr/bin/env bash
# Rebuild a committed reference report:
#   bash reports/make_report.sh paper       the four paper scenarios (waypoint routes), each
#                                           replayed with pafartna, fartna and grid
#   bash reports/make_report.sh real        the Intel Research Lab log and the people bag, and
#                                           the max_far_size sweep on them
#   bash reports/make_report.sh navigation  the four paper experiments in goal mode, each
#                                           recorded with the online pafartna and fartna
set -euo pipefail
cd "$(dirname "$0")/.."
which=${1:?usage: make_report.sh paper|real|navigation}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bundles=()
replay() {  # log name, models...
  local log=$1; shift
  for m in "$@"; do
    pafart replay "$work/$log.mcap" -o "$work/$log-$m" --model "$m" "${extra[@]}" > /dev/null
    bundles+=("$work/$log-$m")
  done
}
extra=()
case "$which" in
  paper)
    for s in exp1-sim-central-changes exp2-object-removed exp3-five-trials exp4-path-opened; do
      pafart record "$s" -o "$work/$s.mcap" > /dev/null
      replay "$s" pafartna fartna grid
    done ;;
  real)
    pafart import carmen datasets/real/intel-lab-gfs-corrected/intel-corrected.log.gz \
      -o "$work/intel-lab.mcap" > /dev/null
    pafart import rosbag \
      datasets/real/leg-tracker-stationary-people-bag/demo_stationary_simple_environment.bag \
      -o "$work/people-bag.mcap" --static-pose 0,0,0 > /dev/null
    replay intel-lab pafartna fartna grid
    replay people-bag pafartna fartna grid
    python reports/sweep_far_size.py > /dev/null ;;  # far_size_sweep.{csv,md,png}
  navigation)
    extra=(--plan-eval)
    for s in exp1-sim-central-changes exp2-object-removed exp3-five-trials exp4-path-opened; do
      for m in pafartna fartna; do  # the robot's online learner; the replay uses the same
        pafart record "$s-goal" --model "$m" -o "$work/$s-goal-$m.mcap" > /dev/null
        replay "$s-goal-$m" "$m"
      done
    done ;;
  *) echo "make_report.sh: unknown report '$which' (paper, real or navigation)" >&2; exit 2 ;;
esac
mkdir -p "reports/$which"
pafart report "${bundles[@]}" -o "reports/$which/report.html" --dpi 100 \
  --save-table "reports/$which/table.md" --save-trials "reports/$which/trials.md"
