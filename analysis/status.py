"""State of every run (or of one study's runs): settled? revolutions done? finished? how fast
(the last session's revolutions per hour of wall time), how long to the target, and the CPU-hours
that takes at the last session's thread count.

    /usr/bin/python3 -m analysis.status [STUDY ...] [--results DIR]
"""
import argparse
import datetime
import os
import sys

from analysis import runs
from yade_scripts import layout, run_meta, runlock


def speed_and_eta(meta, target=None):
    """(simulated revolutions per hour of wall time, hours left to the target (target_rev() unless
    given)) from the last session in meta.json (a running one measured up to its last checkpoint);
    None when unknown."""
    sessions = meta.get("sessions") or []
    if not sessions:
        return None, None
    s = sessions[-1]
    start = datetime.datetime.fromisoformat(s["started"])
    if "ended" in s:
        hours, revs = s.get("wall_s", 0) / 3600, (s.get("to_rev") or 0) - (s.get("from_rev") or 0)
    else:
        hours = (datetime.datetime.fromisoformat(meta.get("updated", s["started"])) - start).total_seconds() / 3600
        revs = (meta.get("revolutions_done") or 0) - (s.get("from_rev") or 0)
    rate = revs / hours if hours > 0 and revs > 0 else None
    target = target_rev(meta) if target is None else target
    if rate is None or target is None or meta.get("state") == run_meta.FINISHED:
        return rate, 0.0 if meta.get("state") == run_meta.FINISHED else None
    return rate, max(0.0, target - meta.get("revolutions_done", 0)) / rate


def target_rev(meta):
    """The revolution the run was last started towards: meta.json's target_rev, else its last
    session's; None when neither says (older meta.json: shown as '-', not as the study's)."""
    sessions = meta.get("sessions") or [{}]
    target = meta.get("target_rev", sessions[-1].get("target_rev"))
    return None if target is None else float(target)


LIVE_STATES = run_meta.LIVE_STATES  # what meta.json says while a process writes the folder


def status_row(run_dir):
    """One line of the table. The state is meta.json's, checked against the folder's lock: a run
    whose meta.json says it is settling or rotating but whose lock no process holds (killed, or
    its node lost) is "stopped (no process)", with the time of its last row; a failed run says why
    (meta.json "failure_kind"); an unreadable meta.json is named, and the other runs still shown."""
    try:
        m = runs.load_meta(run_dir, keys=("params",))
        state = str(m.get("state", "?"))
        live = runlock.lock_holder(run_dir) is not None
        if state in LIVE_STATES and not live:
            t = runs.last_row_time(run_dir) if state == "rotating" else m.get("settle_time_s")
            state = "stopped (no process)" + ("" if t is None else f" at t = {t:.4g} s")
        elif state == "failed" and m.get("failure_kind"):
            state = f"failed: {m['failure_kind']}"
        sessions = m.get("sessions") or [{}]
        target = target_rev(m)
        shown = "-" if target is None else f"{target:.4g}"
        recorded = run_meta.recorded_state(m)
        if state == m.get("state") and recorded != state:  # older code's word, read by today's rule
            state, m = recorded, dict(m, state=recorded)
        if state == run_meta.AT_TARGET or target is None:  # the study's revolutions, and the time to them
            study_rev = m["params"].get("revolutions")
            target = float(study_rev) if study_rev is not None else None
            shown += f" (study {target:.4g})" if target is not None else ""
        closure = (m.get("energy_closure") or {}).get("relative_error")
        rate, eta = (speed_and_eta(m, target) if target is not None and (live or m.get("state") not in LIVE_STATES)
                     else (None, None))
        threads = sessions[-1].get("threads") or 1
        return (m.get("study", "?"), f"seed{m.get('seed', '?')}", state, f"{m.get('revolutions_done', 0):.2f}",
                shown, m.get("n_small", 0) + m.get("n_large", 0),
                "" if closure is None else f"{closure:+.1e}", "" if rate is None else f"{rate:.2f}",
                "" if eta is None else duration(eta), "" if eta is None else f"{eta * threads:.3g}")
    except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError) as e:  # this run only
        parent, seed = os.path.split(os.path.normpath(run_dir))
        return (os.path.basename(parent), seed, f"{layout.META} unreadable ({type(e).__name__}: {e})",
                "", "", "", "", "", "", "")


def duration(hours):
    """Minutes up to two hours, hours up to two days, days beyond."""
    return f"{60 * hours:.0f} min" if hours < 2 else f"{hours:.1f} h" if hours < 48 else f"{hours / 24:.1f} d"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.status", description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="*", help="the studies to show (default: every study with runs)")
    ap.add_argument("--results", default=layout.RESULTS, help="the results folder the run folders are in (default: results/ of the project)")
    args = ap.parse_args(argv)
    runs.results_folder(args.results)
    studies = args.studies or sorted(s for s in os.listdir(args.results) if runs.run_dirs(s, args.results))
    rows = []
    for study in dict.fromkeys(studies):
        for d in runs.run_dirs(study, args.results):
            rows.append(status_row(d))
    if not rows:
        print("status: no runs" + (f" of {', '.join(args.studies)}" if args.studies else "") + f" under {args.results}"
              + (runs.did_you_mean(args.studies[0], args.results) if args.studies else ""), file=sys.stderr)
        return 2
    head = ("study", "run", "state", "rev done", "rev target", "particles", "energy closure (rel. error)", "rev/h", "ETA",
            "CPU-h left")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    for r in [head] + rows:
        print("  ".join(str(v).ljust(w) for v, w in zip(r, widths)))
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("status", main))
