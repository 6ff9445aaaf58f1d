"""Names of the crane signals the controller reads, shared by every part of the validation.

One place for them so the rig file, the sensor stages of the runs, the timing inputs and the
report cannot disagree on which signals exist.
"""

from __future__ import annotations

N_TAGLINES = 4
ANGLES = ("theta1", "psi1", "theta2", "psi2")
RATES = tuple(f"{a}_dot" for a in ANGLES)
TENSIONS = tuple(f"tension_meas_{j}" for j in range(1, N_TAGLINES + 1))
#: crane outputs the controller reads (the signals a sensor stage acts on)
SENSED = (*ANGLES, *RATES, *TENSIONS, "hoist_length")
