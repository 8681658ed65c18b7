#!/usr/bin/env bash
# drum-segregation batch runner: a short dispatcher, meant to be read and edited.
#
#   ./run_all.sh help                    this text (also -h, --help)
#   ./run_all.sh version                 the package's version (also --version)
#   ./run_all.sh                         the default job: setup, run the demo study afresh (in .build/),
#                                        analyse it, check its rows against results/demo/seed0
#   ./run_all.sh setup [--target T]      install packages and build the plugin (no-op when done); T: native
#                                        (the default: this CPU's vector units) or portable (any x86-64)
#   ./run_all.sh test                    setup, then the whole test suite
#   ./run_all.sh run STUDY [--seed K [-j T] | --all-seeds [-j N]] [--revolutions R] [--max-minutes M]
#                                        run (or resume) one seed on T threads, or every seed of the study
#                                        (N at once, one thread each; a failing seed does not stop the
#                                        others; summary at the end)
#   ./run_all.sh analyse STUDY [--seed K] [--force]   order parameters, energy, figures (only what is stale)
#   ./run_all.sh compare STUDY...        compare studies (e.g. scaled_d100 mono_small periodic)
#   ./run_all.sh python SCRIPT [ARGS]    your own script, with the packages importable (analysis.runs.load_run)
#   ./run_all.sh studies                 the studies: description, particles, revolutions, measured CPU-h per rev
#   ./run_all.sh status [STUDY...]       state of the runs: settled, revolutions done, finished
#   ./run_all.sh sweep STUDY --set KEY=V1,V2 [--set ...] [-j N] [--slurm] [--dry-run] [run options]
#                                        one study file per combination (studies/sweeps/STUDY/, validated
#                                        first), every seed of each run (N at once), then compare over them
#   ./run_all.sh report                  every run analysed, REPRODUCTION.md + results/reproduction/
#   ./run_all.sh thin RUN_DIR            analyse every snapshot, then keep one per revolution and the last,
#                                        without velocities (a large folder before a commit; README)
#   ./run_all.sh vtk STUDY|RUN_DIR [--seed K] [--every K] [--out DIR]   snapshots and the turning drum as
#                                        VTK (binary, zlib) + run.pvd for ParaView
#   ./run_all.sh slurm STUDY [--seeds ...] [--time T] [-j N] [--mem M] [--account A] [--partition P]
#                      [--container IMAGE] [--max-particles N] [--target portable] [--dry-run]   an sbatch
#                                        array (one task per seed, checkpoint before the limit, requeue until
#                                        finished; the plugin built once, here)
#   ./run_all.sh bench STUDY [--steps N] [--engine E] [--profile] [--start BED | --drop-seconds S]
#                                        speed, µs per particle-step, from the study's settled bed, a bed
#                                        file (npz), or a bed placed and let fall S seconds
#   ./run_all.sh bench STUDY --against liggghts [--threads 1 2] [--repeats K] [--start BED]
#                                        the same drum in LIGGGHTS, alternating, with the ratio
#
# Runs go to results/<study>/seed<k>/ and resume from their checkpoint when re-run. Paths given
# (a study file, --results, RUN_DIR) are read from the folder you call this from.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")" && pwd)
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"  # the packages, from any folder
PY=/usr/bin/python3
YADE=$ROOT/yade_scripts/yade

setup() { bash "$ROOT/yade_scripts/setup.sh" "$@"; }

analysis_ready() {  # the analysis needs Debian's numpy, pandas and matplotlib (setup installs them)
  $PY -c 'import numpy, pandas, matplotlib' 2>/dev/null && return 0
  echo "run_all.sh $cmd: $PY lacks numpy, pandas or matplotlib: run ./run_all.sh setup first" >&2
  exit 2
}

seeds_of() {  # the seeds listed in a study
  $PY -c 'import sys; from yade_scripts import study
try:
    print(" ".join(map(str, study.load(sys.argv[1])[1]["seeds"])))
except study.StudyError as e:
    print(f"run_all.sh: {e}", file=sys.stderr)
    sys.exit(2)' "$1"
}

check_jobs() {  # check_jobs COMMAND N: -j N is a whole number in [1, layout.MAX_THREADS], else exit 2
  local most; most=$(sed -n 's/^MAX_THREADS = \([0-9]*\).*/\1/p' "$ROOT/yade_scripts/layout.py")
  [[ "$2" =~ ^[1-9][0-9]{0,5}$ ]] && [ "$2" -le "$most" ] ||
    { echo "run_all.sh $1: -j $2: must be a whole number in [1, $most]" >&2; exit 2; }
}

run() {  # run STUDY [--all-seeds] [-j N] [run_study.py options]: flags in any order; the command
  # line is checked (run_study.py --check) before anything is built or started
  local study=$1; shift
  local all=0 jobs=1 seed= rest=()
  while [ $# -gt 0 ]; do
    case "$1" in
      --all-seeds) all=1 ;;
      -j|--jobs) jobs=${2:?"run_all.sh: $1 needs a number"}; shift ;;
      --seed) seed=${2:?"run_all.sh: --seed needs a number"}; rest+=("$1" "$2"); shift ;;
      --seed=*) seed=${1#--seed=}; rest+=("$1") ;;
      *) rest+=("$1") ;;
    esac
    shift
  done
  check_jobs run "$jobs"
  if [ "$all" = 1 ] && [ -n "$seed" ]; then
    echo "run_all.sh run: --seed $seed with --all-seeds: one or the other (--all-seeds runs every seed the study lists)" >&2
    exit 2
  fi
  $PY -c 'import numpy' 2>/dev/null || setup  # a fresh machine: Debian's packages first, to check with
  local a; for a in "${rest[@]}"; do  # run --check: the check alone, with its confirmation (no build, no YADE)
    [ "$a" = --check ] && exec $PY -m yade_scripts.run_study "$study" "${rest[@]}"
  done
  $PY -m yade_scripts.run_study "$study" "${rest[@]}" --check >/dev/null || exit 2
  setup  # then what is missing is built (a no-op when done)
  if [ "$all" = 0 ]; then  # one seed: -j N is its threads (OpenMP)
    exec "$YADE" -j "$jobs" "$ROOT/yade_scripts/run_study.py" "$study" "${rest[@]}"  # exec: signals reach the simulation
  fi
  local seeds; seeds=$(seeds_of "$study")
  local name; name=$(basename "$study" .toml)
  local logs="$ROOT/.build/all_seeds/$name-$(date -u +%Y%m%dT%H%M%SZ)-$$"  # the seeds' logs, beside the build (ignored by git)
  mkdir -p "$logs"
  local pids=() stopping=0
  # a stop request (SIGTERM, SIGINT) goes on to every running seed, which checkpoints and pauses;
  # no further seed starts, and the summary waits for them all
  trap 'stopping=1; kill -TERM "${pids[@]}" 2>/dev/null' TERM INT HUP
  for s in $seeds; do
    while [ "$stopping" = 0 ] && [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
    [ "$stopping" = 1 ] && break
    ( rc=0
      trap 'kill -TERM "$child" 2>/dev/null' TERM INT HUP  # the subshell hands the request to its simulation
      "$YADE" "$ROOT/yade_scripts/run_study.py" "$study" --seed "$s" "${rest[@]}" > "$logs/seed$s.log" 2>&1 &
      child=$!
      while :; do wait "$child" && rc=0 || rc=$?; kill -0 "$child" 2>/dev/null || break; done  # to its own exit
      echo $rc > "$logs/seed$s.rc" ) &
    pids+=($!)
    echo "run_all.sh: $study seed $s started (log: $logs/seed$s.log)"
  done
  while [ -n "$(jobs -rp)" ]; do wait || true; done  # every seed to its end or its checkpoint
  local failed=0
  [ "$stopping" = 1 ] && echo "run_all.sh: $study: stopped on request; the seeds started have checkpointed"
  echo "run_all.sh: $study, every seed:"
  for s in $seeds; do
    [ -e "$logs/seed$s.rc" ] || { echo "  seed $s: not started"; continue; }
    local rc; rc=$(cat "$logs/seed$s.rc")
    local state; state=$($PY -m yade_scripts.run_meta state "$(results_dir "${rest[@]}")" "$name" "$s")
    [ "$rc" = 0 ] || failed=1
    echo "  seed $s: exit $rc, $state"
  done
  return $failed
}

results_dir() {  # the --results folder among run_study.py options (default results/)
  local dir=$ROOT/results
  while [ $# -gt 0 ]; do [ "$1" = "--results" ] && dir=$2; shift; done
  echo "$dir"
}

COMMANDS="setup test run analyse compare status studies python thin report sweep slurm vtk bench version help"

usage() {  # the header above, every command with its options
  sed -n '2,/^set -euo/{/^set -euo/d;p}' "$0" | sed 's/^# \{0,1\}//'
}

did_you_mean() {  # the nearest command to $1 (shares its first two letters), or nothing
  local c
  for c in $COMMANDS; do [ "${c:0:2}" = "${1:0:2}" ] && { echo " (did you mean '$c'?)"; return; }; done
}

wants_help() { local a; for a in "$@"; do case "$a" in -h|--help) return 0 ;; esac; done; return 1; }

command_help() {  # COMMAND --help: its options, without building and without YADE
  case "$1" in
    run) $PY -m yade_scripts.run_study --help | sed 's/^usage: run_study.py/usage: .\/run_all.sh run/'
         echo "  -j N, --jobs N        one seed: its OpenMP threads; --all-seeds: the seeds run at once (default 1)"
         echo "  --all-seeds           every seed of the study (a summary at the end; SIGTERM pauses them all)" ;;
    analyse|analyze) $PY -m analysis.report --help ;;
    compare) $PY -m analysis.compare --help ;;
    status) $PY -m analysis.status --help ;;
    studies) $PY -m analysis.studies --help ;;
    thin) $PY -m analysis.thin --help ;;
    report) $PY -m analysis.reproduction --help ;;
    vtk) $PY -m analysis.vtk_export --help ;;
    sweep) $PY -m yade_scripts.sweep --help
           echo "  -j N                  the seeds of each combination run N at once (one thread each)"
           echo "  --slurm               submit each combination as an sbatch array (./run_all.sh slurm) instead"
           echo "  other options (--revolutions, --max-minutes, --results) go to each run" ;;
    *) usage | sed -n "/^  \.\/run_all\.sh $1\b/,/^  \.\/run_all\.sh [a-z]/p" | sed '$d' | grep . || usage ;;
  esac
}

cmd=${1:-default}
[ $# -gt 0 ] && shift
if [ "$cmd" != slurm ] && [ "$cmd" != python ] && wants_help "$@"; then command_help "$cmd"; exit 0; fi
case "$cmd" in
  help|-h|--help) usage; exit 0 ;;
  version|--version) echo "drum-segregation $(cat "$ROOT/VERSION")"; exit 0 ;;
  default)  # a fresh demo run (never the committed one), analysed, checked against the reference
    setup
    out=$ROOT/.build/default_job
    rm -rf "$out"
    start=$(date +%s)
    "$YADE" "$ROOT/yade_scripts/run_study.py" demo --results "$out"
    $PY -m analysis.report "$($PY -m yade_scripts.layout run-dir "$out" demo 0)"
    $PY -m analysis.demo_check "$($PY -m yade_scripts.layout run-dir "$out" demo 0)" \
      "$($PY -m yade_scripts.layout run-dir "$ROOT/results" demo 0)" --wall-s $(( $(date +%s) - start )) ;;
  setup) setup "$@" ;;
  test)  # pytest's temporary folders under .build/test_tmp, removed when every test passed (kept to look at if not)
    setup
    tmp=$ROOT/.build/test_tmp
    rm -rf "$tmp"
    rc=0 where=tests
    for a in "$@"; do case "$a" in tests|tests/*) where= ;; esac; done  # test files named: those alone
    cd "$ROOT" && $PY -m pytest -q -p no:cacheprovider --basetemp "$tmp" $where "$@" || rc=$?
    if [ "$rc" = 0 ]; then rm -rf "$tmp"; else echo "run_all.sh test: the tests' folders are kept in $tmp" >&2; fi
    exit "$rc" ;;
  run)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh run STUDY [options]" >&2; exit 2; }
    run "$@" ;;
  analyse|analyze)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh analyse STUDY [--seed K] [--force]" >&2; exit 2; }
    analysis_ready
    exec $PY -m analysis.report "$@" ;;  # exec, as each command of one process below: a signal reaches it
  compare)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh compare STUDY..." >&2; exit 2; }
    analysis_ready
    exec $PY -m analysis.compare "$@" ;;
  status) analysis_ready; exec $PY -m analysis.status "$@" ;;
  studies) analysis_ready; exec $PY -m analysis.studies "$@" ;;
  python) analysis_ready; exec $PY "$@" ;;  # PYTHONPATH holds the project (above)
  thin)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh thin RUN_DIR [--last-revs R] [--dry-run]" >&2; exit 2; }
    analysis_ready
    exec $PY -m analysis.thin "$@" ;;
  report) analysis_ready; exec $PY -m analysis.reproduction "$@" ;;
  sweep)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh sweep STUDY --set KEY=V1,V2 [--set ...] [-j N] [--slurm] [--dry-run]" >&2; exit 2; }
    analysis_ready
    base=$1; shift
    sweep_args=() run_args=() jobs=1 to_slurm=0 dry=0 results=$ROOT/results
    while [ $# -gt 0 ]; do
      case "$1" in
        --set|--folder) sweep_args+=("$1" "${2:?"run_all.sh sweep: $1 needs a value"}"); shift ;;
        --max-particles) sweep_args+=("$1" "${2:?"run_all.sh sweep: $1 needs a number"}"); run_args+=("$1" "$2"); shift ;;
        -j|--jobs) jobs=${2:?"run_all.sh sweep: $1 needs a number"}; shift ;;
        --slurm) to_slurm=1 ;;
        --dry-run) dry=1 ;;
        --results) results=${2:?"run_all.sh sweep: --results needs a folder"}; run_args+=("$1" "$2"); shift ;;
        *) run_args+=("$1") ;;
      esac
      shift
    done
    check_jobs sweep "$jobs"
    [ "$dry" = 1 ] && { $PY -m yade_scripts.sweep "$base" "${sweep_args[@]}" --dry-run; exit $?; }  # the files' text
    files=$($PY -m yade_scripts.sweep "$base" "${sweep_args[@]}") || exit 2
    printf 'run_all.sh sweep: %s\n' $files
    if [ "$to_slurm" = 1 ]; then
      for f in $files; do "$0" slurm "$f" "${run_args[@]}" || exit $?; done
      exit 0
    fi
    # -j N: N combinations at once (each its seeds one after another); a stop request (TERM, INT, HUP)
    # goes on to every running combination, whose seeds checkpoint and pause, and no further one starts
    failed=0 names=() cpids=() stopping=0
    trap 'stopping=1; kill -TERM "${cpids[@]}" 2>/dev/null' TERM INT HUP
    for f in $files; do
      while [ "$stopping" = 0 ] && [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
      [ "$stopping" = 1 ] && break
      ( run "$f" --all-seeds -j 1 "${run_args[@]}" ) &  # run's own trap pauses its seeds on TERM
      cpids+=($!)
      names+=("$(basename "$f" .toml)")
    done
    for p in "${cpids[@]}"; do
      while :; do wait "$p" && break; rc=$?; kill -0 "$p" 2>/dev/null || { [ "$rc" = 0 ] || failed=1; break; }; done
    done
    [ "$stopping" = 1 ] && { echo "run_all.sh sweep: stopped on request; the runs started have checkpointed"; exit 0; }
    $PY -m analysis.compare "${names[@]}" --results "$results" --name "sweep-$(basename "$base" .toml)" || failed=1
    exit $failed ;;
  slurm)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh slurm STUDY [--seeds ...] [--time T] [--grace-seconds S] [-j N] [--mem M] [--account A] [--partition P] [--container IMAGE] [--max-particles N] [--target portable] [--dry-run]" >&2; exit 2; }
    dry=0; args=(); target=(); image=
    while [ $# -gt 0 ]; do
      case "$1" in
        -h|--help) $PY -m yade_scripts.slurm_array --help
                   echo "  --target portable     build the plugin for any x86-64 (nodes unlike the login node)"
                   echo "  --dry-run             print the script, submit nothing"; exit 0 ;;
        --dry-run) dry=1 ;;
        --target) target=(--target "${2:?"run_all.sh slurm: --target needs native or portable"}"); shift ;;
        --container) image=${2:?"run_all.sh slurm: --container needs an image"}; args+=("$1" "$2"); shift ;;
        *) args+=("$1") ;;
      esac
      shift
    done
    script=$($PY -m yade_scripts.slurm_array "${args[@]}") || exit 2
    if [ "$dry" = 1 ]; then printf '%s\n' "$script"; exit 0; fi
    command -v sbatch >/dev/null || { echo "run_all.sh slurm: sbatch not found (use --dry-run to see the script)" >&2; exit 2; }
    # the plugin is built here, once, before any task starts (in the image with --container)
    if [ -n "$image" ]; then
      "$(command -v apptainer || command -v singularity)" exec --bind "$ROOT" "$image" "$ROOT/run_all.sh" setup "${target[@]}"
    else
      setup "${target[@]}"
    fi
    mkdir -p "$($PY -m yade_scripts.slurm_array "${args[@]}" --print-logs-folder)"
    printf '%s\n' "$script" | sbatch ;;
  vtk)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh vtk STUDY|RUN_DIR [--seed K] [--every K] [--out DIR]" >&2; exit 2; }
    analysis_ready
    exec $PY -m analysis.vtk_export "$@" ;;
  bench)
    [ $# -ge 1 ] || { echo "usage: ./run_all.sh bench STUDY [--against liggghts] [options]" >&2; exit 2; }
    against=none bench_args=()  # --against CODE anywhere among the options
    while [ $# -gt 0 ]; do
      if [ "$1" = "--against" ]; then against=${2:-}; [ $# -ge 2 ] && shift; else bench_args+=("$1"); fi
      shift
    done
    case "$against" in
      none) setup; exec "$YADE" "$ROOT/yade_scripts/benchmark.py" "${bench_args[@]}" ;;
      liggghts) setup; $PY -m benchmarks.against_liggghts "${bench_args[@]}" --check || exit $?  # before installing it
                bash "$ROOT/yade_scripts/setup.sh" liggghts
                exec $PY -m benchmarks.against_liggghts "${bench_args[@]}" ;;
      *) echo "run_all.sh: bench --against: only 'liggghts' is known (got '$against')" >&2; exit 2 ;;
    esac ;;
  *) echo "run_all.sh: unknown command '$cmd'$(did_you_mean "$cmd"); the commands: ${COMMANDS// /, } (./run_all.sh help)" >&2
     exit 2 ;;
esac
