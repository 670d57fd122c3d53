"""Measured accuracy limits of the discretisation: one table, quoted by the summaries' warnings.

Each entry records a measured change of C_T and eta under refinement, what was refined, and on
which case, so the warnings printed next to a result state numbers that were actually measured
(docs/method.md §12 gives the full convergence tables). Re-measure and update an entry here,
never in the strings that quote it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MeasuredChange:
    """Relative change of C_T and eta when one numerical knob is refined.

    Attributes
    ----------
    knob : str
        What was refined, as the user writes it (e.g. "chordwise 24 -> 48").
    case : str
        The case it was measured on.
    d_thrust, d_eta : float
        Relative changes of C_T and eta. [-]
    """

    knob: str
    case: str
    d_thrust: float
    d_eta: float

    def quote(self) -> str:
        """'-5.3% / -3.2% from chordwise 24 -> 48 on the default case'."""
        return f"{100 * self.d_thrust:+.1f}% / {100 * self.d_eta:+.1f}% from {self.knob} on {self.case}"


#: Panels per side from which C_T and eta are within a few % of their chordwise limit: on the
#: default case 48 -> 96 changes C_T by -2.4% and eta by -1.0%, and N_c = 48 is 4.8% (C_T) and
#: 1.5% (eta) from the Richardson limit of the 48 / 96 / 192 rungs (docs/method.md §12.1).
CONVERGED_CHORDWISE = 48

#: The default numerics' chordwise mesh; with N_s 32 and 80 steps a period it is within 2% of
#: converged on the default case (C_T +1.8%, eta +0.3%; docs/method.md §13.1).
DEFAULT_CHORDWISE = 192

#: Measured distance of C_T and eta above their chordwise limit (extrapolated from the 48 / 96 / 192
#: rungs, order 1.1 in C_T) on the default case, N_s 16, 40 steps a period (docs/method.md §12.1).
CHORDWISE_LIMIT_DISTANCE = {48: (0.048, 0.015), 96: (0.022, 0.005), 192: (0.011, 0.002)}

#: Below this many panels per side the pressure-integrated thrust is far from converged
#: (tens of % on coarse chordwise meshes, below 16 per side).
COARSE_CHORDWISE = 20

CHORDWISE_DEFAULT_CASE = MeasuredChange("chordwise 24 -> 48", "the default case", -0.055, -0.033)
CHORDWISE_PASSIVE_CASE = MeasuredChange("chordwise 20 -> 40", "the passive s/c = 4 paper case", -0.132, -0.110)

#: Steps a period below which the active law's C_T and eta are not within about 1% of converged
#: in the time step: its dwell at theta = 0 near the heave extremes lasts 4% of a period at A = 7 deg
#: (St 0.3), under two steps at 40 a period. Measured with the switch impulses counted exactly and
#: the jumps of mu_K shed as steps (tbem 0.2.4; docs/method.md §8.2, §12.4), N_c 12, N_s 10,
#: prescribed wake: 40 -> 80 steps moves C_T 0.13528 -> 0.13657 and eta 0.6956 -> 0.7064; from 80
#: on C_T stays within 0.15% and eta within 0.3% of the 640-step values.
ACTIVE_LAW_STEPS = 80
ACTIVE_LAW_TIME_STEP = MeasuredChange("40 -> 80 steps a period", "the active s/c = 4, A = 7 deg case (N_c 12)",
                                      +0.0095, +0.0155)

#: Steps a period across the active law's dwell at theta = 0 (at each heave extreme, where
#: |hdot| <= U tan A) from which C_T and eta are within about 1% of converged in the time step. The
#: dwell is asin(tan A / (pi St)) / pi of a period for a sinusoidal heave: 4.2% at A = 7 deg, St 0.3
#: (3.3 steps at 80 a period: within 1%; 1.7 steps at 40: eta 2.8% low on the paper's APC cases), but
#: 1.2% at A = 4 deg, St 0.6. Measured there (s/c 2, N_c 12, N_s 10, prescribed wake, 3 periods,
#: tbem 0.2.6), C_T 0.18678 / 0.13512 / 0.10533 / 0.10265 and eta 0.13955 / 0.09219 / 0.06899 /
#: 0.06752 at 40 / 80 / 160 / 320 steps a period, dwells of 0.5 / 0.9 / 1.9 / 3.8 steps: 80 steps is
#: 32% / 37% above the 320-step values, 160 steps 2.6% / 2.2% (docs/method.md §12.4).
ACTIVE_LAW_DWELL_STEPS = 3
ACTIVE_LAW_SHORT_DWELL = MeasuredChange("80 -> 320 steps a period", "the active s/c = 2, St 0.6, A = 4 deg case "
                                        "(N_c 12; a dwell of 1.2% of a period)", -0.2403, -0.2676)
