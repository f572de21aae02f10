"""The published numbers of Cheng & Hu (2014) that this package reproduces.

One place for them: the offline Table 2 command, the demo's report and the tests read
them from here. Times are 2 % settling times [s]; targets in rad.
"""

from __future__ import annotations

import math

#: Table 2, PTOS without speed limit, by target / pi.
TABLE2_PTOS: dict[int, float | None] = {1: None, 2: 0.131, 4: 0.172, 8: 0.235, 16: 0.325}
#: Table 2, PTOS with v_m = 100 rad/s, by target / pi.
TABLE2_PTOS_VM100: dict[int, float | None] = {1: None, 2: 0.131, 4: 0.181, 8: 0.296, 16: 0.535}
#: Fig. 9 (experiment on the PMSM, no load): settling time by target / pi.
FIG9_SETTLING: dict[int, float] = {1: 0.106, 2: 0.128, 4: 0.172}
#: Rated torque of the 60CB020C motor [N m] (Section 5).
RATED_TORQUE = 0.64
#: Speed limit of Table 2's second row [rad/s].
TABLE2_V_MAX = 100.0


def target_of(multiple: int) -> float:
    """The target ``multiple`` * pi [rad]."""
    return multiple * math.pi
