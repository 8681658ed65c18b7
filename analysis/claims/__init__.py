"""The paper's claims about its sequence of states, each judged on one run in the window where
the paper places it, located on that run's own timeline (analysis/timeline.py). The same judges
serve the scaled drums and the paper's drum.

A judge takes a run (runs.RunTables) and returns a verdicts.Verdict. A phenomenon and when it
came are separate rows: `first_cycle` says whether the run has a common minimum of phi_o and phi_a
with a fast rise and a quasi-plateau after it; `first_cycle_timing` says at which revolution,
against the paper's 11, so that a late phenomenon reads as late, not as absent. A run that has
not reached a stage says which stage its claim waits for.

Windows: the "mixed start" is the last_rev revolutions from the measured end of the spin-up
(never the spin-up itself); the "early stage" runs from the spin-up's end to the start of the
relaxation (else the first common minimum); the "final state" is the last last_rev revolutions
once the timeline has reached it. Plain numpy/pandas.
"""
from analysis.claims.bed import axial_at_the_ends, paper_repose, repose_at_the_ends
from analysis.claims.controls import periodic_no_axial, periodic_no_oscillations, periodic_radial
from analysis.claims.energy import (dissipation_rise, dissipation_rise_timing, early_dissipation, final_by_class,
                                    final_drop, final_least, power, relaxation, relaxation_timing, second_transition)
from analysis.claims.structure import (first_cycle, first_cycle_timing, oscillation_period, oscillations_in_rise,
                                       oscillations_on_plateau, radial_first, radial_timing, second_cycle,
                                       second_cycle_start, second_cycle_timing)
# the judges' windows and stages, for the report and the scale table
from analysis.claims.windows import (change, final_window, mixed_start, plateau_of, radial_note,  # noqa: F401
                                     rise_of, window_mean)

# The sequence of states, in the paper's order: the same judges on every drum
SEQUENCE = (radial_first, radial_timing, first_cycle, first_cycle_timing, oscillations_in_rise, oscillation_period,
            oscillations_on_plateau, early_dissipation, relaxation, relaxation_timing, power, dissipation_rise,
            dissipation_rise_timing, second_cycle_start, second_transition, second_cycle, second_cycle_timing,
            final_least, final_drop, final_by_class, axial_at_the_ends)

# The periodic controls, each judged against its walled drum (judge(run, walled)): the paper's claim
# that without end walls there is no axial segregation and no fast oscillations, the core still forms
CONTROL_SEQUENCE = (periodic_no_axial, periodic_radial, periodic_no_oscillations)

# The figure each claim's row points to, by kind (analysis/figures.py: RUN_FIGURES, REPORT_FIGURES);
# a test holds it against every judge of SEQUENCE, the report's other rows and the controls
FIGURE_OF = {
    **{judge: "order_parameters" for judge in (radial_first, radial_timing, first_cycle, first_cycle_timing,
                                               oscillations_in_rise, oscillation_period, oscillations_on_plateau,
                                               second_cycle_start, second_cycle, second_cycle_timing)},
    **{judge: "dissipation" for judge in (early_dissipation, relaxation, relaxation_timing, dissipation_rise,
                                          dissipation_rise_timing, second_transition, final_least, final_drop,
                                          final_by_class)},
    power: "power",
    axial_at_the_ends: "bed_views",
    paper_repose: "repose_profile", repose_at_the_ends: "repose_profile",
    **{judge: "order_parameters" for judge in CONTROL_SEQUENCE},
}
