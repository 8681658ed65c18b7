#!/usr/bin/env bash
# drum-segregation batch runner: a short dispatcher, meant to be read and edited.
#
#   ./run_all.sh                         the default job: setup, run the demo study afresh (in .build/),
#                                        analyse it, check its rows against results/demo/seed0
#   ./run_all.sh setup                   install packages and build the plugin (no-op when done)
#   ./run_all.sh test                    setup, then the whole test suite
#   ./run_all.sh run STUDY [--seed K | --all-seeds] [--revolutions R] [--max-minutes M]
#                                        run (or resume) one seed, or every seed of the study
#   ./run_all.sh analyse STUDY [--seed K] [--force]   order parameters, energy, figures (only what is stale)
#   ./run_all.sh compare STUDY...        compare studies (e.g. scaled_d100 mono_small periodic)
#   ./run_all.sh status [STUDY...]       state of the runs: settled, revolutions done, finished
#   ./run_all.sh bench STUDY [--steps N] [--engine E] [--profile]   speed, µs per particle-step
#   ./run_all.sh bench STUDY --against liggghts [--threads 1 2] [--repeats K]
#                                        the same drum in LIGGGHTS, alternating, with the ratio
#
# Runs go to results/<study>/seed<k>/ and resume from their checkpoint when re-run.
set -euo pipefail
cd "$(dirname "$0")"
PY=/usr/bin/python3
YADE=yade_scripts/yade

setup() { bash yade_scripts/setup.sh; }

seeds_of() {  # the seeds listed in a study
  $PY -c 'import sys; sys.path.insert(0, "yade_scripts"); import study
try:
    print(" ".join(map(str, study.load(sys.argv[1])[1]["seeds"])))
except study.StudyError as e:
    sys.exit(f"run_all.sh: {e}")' "$1"
}

run() {
  local study=$1; shift
  if [ "${1:-}" = "--all-seeds" ]; then
    shift
    local seeds; seeds=$(seeds_of "$study")
    for s in $seeds; do $YADE yade_scripts/run_study.py "$study" --seed "$s" "$@"; done
  else
    exec $YADE yade_scripts/run_study.py "$study" "$@"  # exec: signals reach the simulation
  fi
}

cmd=${1:-default}
[ $# -gt 0 ] && shift
case "$cmd" in
  default)  # a fresh demo run (never the committed one), analysed, checked against the reference
    setup
    out=.build/default_job
    rm -rf "$out"
    start=$(date +%s)
    $YADE yade_scripts/run_study.py demo --results "$out"
    $PY -m analysis.report "$out/demo/seed0"
    $PY -m analysis.demo_check "$out/demo/seed0" results/demo/seed0 --wall-s $(( $(date +%s) - start )) ;;
  setup) setup ;;
  test)
    setup
    $PY -m pytest -q tests "$@" ;;
  run)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh run STUDY [options]" >&2; exit 2; }
    setup
    run "$@" ;;
  analyse|analyze)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh analyse STUDY [--seed K] [--force]" >&2; exit 2; }
    $PY -m analysis.report "$@" ;;
  compare)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh compare STUDY..." >&2; exit 2; }
    $PY -m analysis.compare "$@" ;;
  status) $PY -m analysis.status "$@" ;;
  bench)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh bench STUDY [--against liggghts] [options]" >&2; exit 2; }
    setup
    if [ "${2:-}" = "--against" ]; then
      [ "${3:-}" = "liggghts" ] || { echo "run_all.sh: bench --against: only 'liggghts' is known (got '${3:-}')" >&2; exit 2; }
      bash yade_scripts/setup.sh liggghts
      study=$1; shift 3
      $PY benchmarks/against_liggghts.py "$study" "$@"
    else
      $YADE yade_scripts/benchmark.py "$@"
    fi ;;
  *) echo "run_all.sh: unknown command '$cmd' (setup, test, run, analyse, compare, status, bench)" >&2; exit 2 ;;
esac
