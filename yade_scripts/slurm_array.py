"""An sbatch array script for a study: one task per seed, checkpoint before the time limit,
requeue until the run is finished.

    /usr/bin/python3 -m yade_scripts.slurm_array STUDY [--seeds 0 1 ...] [--time 48:00:00]
           [--grace-seconds 300] [--revolutions R] [--results DIR] [--partition P] [--account A]
           [--mem M] [-j THREADS] [--container IMAGE] [--max-particles N]
    (./run_all.sh slurm STUDY [...] [--target portable] [--dry-run] prints it or submits it)

SLURM sends SIGTERM to the batch shell `--grace-seconds` before the limit (`--signal=B:TERM@`);
the shell passes it to the run, which checkpoints within seconds and exits (state "paused");
the shell then requeues its own array task only if the run paused (exit 0, state "paused" or
"paused while settling"), and the requeued task resumes from the checkpoint. A run that
finished, or that cannot go on (bad input or a damaged folder, exit 2; folder locked, 3; failed,
4 or 5), ends its task with its exit code and a line in the log. Each task runs the simulation
directly (yade_scripts/yade, -j THREADS OpenMP threads on --cpus-per-task=THREADS), inside an
Apptainer/Singularity image with --container: the plugin is built once, at submission
(`./run_all.sh slurm` runs setup, in the image with --container; `--target portable` for a
cluster whose nodes differ), and no task ever builds it. Each task's command line is checked
as the run checks it (run_study.checked) before anything is written or submitted: a value that
every task would refuse (--revolutions, a study above --max-particles) is said once, here. Plain
Python (no YADE).
"""
import argparse
import os
import re
import shlex
import sys

from yade_scripts import layout, run_control, run_meta, run_study, study
from yade_scripts.layout import ROOT

TEMPLATE = """#!/bin/bash
#SBATCH --job-name=drum-{name}
#SBATCH --array=0-{last}
#SBATCH --cpus-per-task={threads}
#SBATCH --ntasks=1
#SBATCH --time={time}
#SBATCH --signal=B:TERM@{grace}
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output={logs}/{name}_%A_%a.log
{extra}# written by yade_scripts/slurm_array.py for study {name}: one task per seed
stop=0; pid=
trap 'stop=1; [ -z "$pid" ] || kill -TERM "$pid" 2>/dev/null' TERM INT   # SLURM's warning, from the first moment
seeds=({seeds})
seed=${{seeds[$SLURM_ARRAY_TASK_ID]}}
cd {root}
echo "task $SLURM_ARRAY_TASK_ID (seed $seed) on $(hostname), restart ${{SLURM_RESTART_COUNT:-0}}"
# the simulation itself (built at submission; a task never builds), its signals its own
{container}yade_scripts/yade -j {threads} yade_scripts/run_study.py {study} --seed "$seed" --results {results}{options} &
pid=$!
[ "$stop" = 0 ] || kill -TERM "$pid" 2>/dev/null   # a warning that came before the run had started
rc=0
wait "$pid" || rc=$?
while kill -0 "$pid" 2>/dev/null; do rc=0; wait "$pid" || rc=$?; done   # woken by the trap: wait for the pause
state=$(/usr/bin/python3 -m yade_scripts.run_meta state {results} {name_arg} "$seed")
case "$state" in {go_on}) go_on=1 ;; *) go_on=0 ;; esac
# go on in a new task: paused on the signal (exit 0), or stopped by it before the run could catch it
# (exit 143, the folder as a kill leaves it: whole); never a run that ended or cannot go on
if [ "$go_on" = 1 ] && {{ [ "$rc" = 0 ] || {{ [ "$stop" = 1 ] && [ "$rc" = 143 ]; }}; }}; then
  echo "seed $seed: exit $rc, $state: requeued"
  scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"; exit 0
fi
echo "seed $seed: exit $rc, state $state: not requeued"   # ended, or cannot go on (run_study.py's exit codes)
exit $rc
"""

# what `#SBATCH` lines cannot hold (sbatch splits them at white space; quotes are not the shell's)
SBATCH_UNSAFE = re.compile(r"[\s\"'\\$`]")


def logs_folder(results, logs=None):
    """Where the tasks' logs go: <results>/slurm-logs unless given."""
    return os.path.abspath(logs or os.path.join(results, "slurm-logs"))


def task_options(revolutions=None, max_particles=None):
    """The run_study.py options every task's run gets beside its seed and results folder."""
    return [a for k, v in (("--revolutions", revolutions), ("--max-particles", max_particles)) if v is not None
            for a in (k, str(v))]


def script(study_arg, seeds=None, time="48:00:00", grace_seconds=300, revolutions=None, results=None,
           partition=None, logs=None, account=None, mem=None, threads=1, container=None, max_particles=None):
    results = os.path.abspath(results or layout.RESULTS)
    options = task_options(revolutions, max_particles)
    # the tasks' line as their runs will check it (study.StudyError); the seeds, the one part that differs, below
    name, p, *_ = run_study.checked(run_study.parse_args([study_arg, "--results", results, *options]))
    seeds = list(p["seeds"] if seeds is None else seeds)
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise study.StudyError(f"--seeds = {seeds!r}: must be distinct integers >= 0")
    if not re.fullmatch(r"(\d+-)?\d{1,3}(:\d{2}){0,2}", time):
        raise study.StudyError(f"--time = {time!r}: not a SLURM time (e.g. 48:00:00, 2-00:00:00, 90)")
    if grace_seconds < 10:
        raise study.StudyError(f"--grace-seconds = {grace_seconds!r}: must be >= 10")
    if not (type(threads) is int and 1 <= threads <= layout.MAX_THREADS):
        raise study.StudyError(f"-j = {threads!r}: must be a whole number of threads in [1, {layout.MAX_THREADS}]")
    if mem is not None and not re.fullmatch(r"\d+[KMGT]?", mem):
        raise study.StudyError(f"--mem = {mem!r}: not a SLURM memory size (e.g. 4G, 4096M)")
    for what, value in (("--partition", partition), ("--account", account)):
        if value is not None and not re.fullmatch(r"[A-Za-z0-9_.,-]+", value):
            raise study.StudyError(f"{what} = {value!r}: not a SLURM name")
    if container is not None and not os.path.isfile(container):
        raise study.StudyError(f"--container = {container!r}: no such image file")
    logs = logs_folder(results, logs)
    for what, value in (("the study's name", name), ("the logs folder (--results)", logs)):
        if SBATCH_UNSAFE.search(value):
            raise study.StudyError(f"{what} {value!r} holds a space, quote or '$': an #SBATCH line cannot hold it; "
                                   "choose a name or --results folder without them")
    # the states in which a task requeues itself (a batch task's case pattern)
    # (a live state or no folder yet: the signal came before the run could catch it, its exit is then 143)
    go_on = "|".join(shlex.quote(s) for s in (run_meta.PAUSED_STATES + run_meta.LIVE_STATES
                                              + (run_meta.SETTLED, run_meta.NO_RUN_FOLDER)))
    return TEMPLATE.format(
        name=name, name_arg=shlex.quote(name), go_on=go_on, last=len(seeds) - 1, time=time, grace=grace_seconds,
        root=shlex.quote(ROOT),
        study=shlex.quote(os.path.abspath(study.study_path(study_arg))), seeds=" ".join(map(str, seeds)),
        results=shlex.quote(results), logs=logs,
        options="".join(f" {shlex.quote(a)}" for a in options), threads=threads,
        extra="".join(f"#SBATCH --{k}={v}\n" for k, v in (("partition", partition), ("account", account),
                                                          ("mem", mem)) if v),
        container=f"{container_prefix(container)} " if container else "")


def container_prefix(image):
    """The command that runs a task inside an Apptainer (or Singularity) image, the project bound in."""
    return (f"$(command -v apptainer || command -v singularity) exec --bind {shlex.quote(ROOT)} "
            f"{shlex.quote(os.path.abspath(image))}")


def main(argv):
    run_control.quiet_when_closed()  # its text may be read by `| head`
    ap = argparse.ArgumentParser(prog="slurm_array.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="a study's name (studies/NAME.toml) or a study file's path")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="the seeds, one task each (default: the "
                    "study's seeds)")
    ap.add_argument("--time", default="48:00:00", help="each task's time limit (sbatch --time; default 48:00:00); "
                    "a task checkpoints before it and requeues itself")
    ap.add_argument("--grace-seconds", type=int, default=300, help="seconds before the limit at which SLURM asks "
                    "the run to checkpoint and pause (default 300)")
    ap.add_argument("--revolutions", type=float, default=None, help="each task's run: up to this many revolutions "
                    "(default: the study's)")
    ap.add_argument("--results", default=None, help="the results folder the run folders are in (default: results/ of the project)")
    ap.add_argument("--partition", default=None, help="the SLURM partition (queue)")
    ap.add_argument("--account", default=None, help="the SLURM account to charge")
    ap.add_argument("--mem", default=None, help="memory per task, e.g. 4G (a paper-scale run needs ~0.2 GB)")
    ap.add_argument("-j", "--threads", type=int, default=1, help="OpenMP threads per task (its --cpus-per-task)")
    ap.add_argument("--container", default=None, help="an Apptainer/Singularity image to run each task in")
    ap.add_argument("--max-particles", type=int, default=None,
                    help=f"each task's run: allow a study above run_study.py's guard ({run_study.MAX_PARTICLES:,} "
                         "particles)")
    ap.add_argument("--print-logs-folder", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.print_logs_folder:  # for run_all.sh: where sbatch will write the logs (made before submitting)
        print(logs_folder(os.path.abspath(args.results or layout.RESULTS)))
        return 0
    try:
        text = script(args.study, args.seeds, args.time, args.grace_seconds, args.revolutions, args.results,
                      args.partition, account=args.account, mem=args.mem, threads=args.threads,
                      container=args.container, max_particles=args.max_particles)
    except study.StudyError as e:
        print(f"slurm_array.py: {e}", file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
