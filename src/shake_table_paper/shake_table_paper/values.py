"""The parameters of Enokida, Ikago & Kajiwara (2022) that the project's defaults come from.

Plain numbers (SI units), one definition each; the cores' dataclasses take their defaults from here, the nodes
their parameter defaults from the dataclasses, and the launcher its values from the dataclasses too.
"""

from __future__ import annotations

# -- Section 3.1 and Eq. 16: the bare table's equivalent closed loop (Eq. 2) -------------------------------------
#: Table mass m0 = m0b [kg].
TABLE_M0 = 200.0
#: Equivalent table damping c0 [N s/m].
TABLE_C0 = 19.8e3
#: Equivalent table stiffness k0 = k0b [N/m].
TABLE_K0 = 313.38e3
#: Pure delay tau of the table loop [s]; the controller's model delay tau_bar is the same.
TABLE_DELAY = 0.004

# -- Section 3.1: the SDOF structure (Eq. 3) and its trilinear spring (Eq. 11) ---------------------------------
#: Structure mass m1 [kg].
STRUCTURE_M1 = 200.0
#: Structure damping c1 [N s/m].
STRUCTURE_C1 = 54.54
#: Structure initial stiffness k1 [N/m].
STRUCTURE_K1 = 37.18e3
#: First and second elastic limits delta11, delta12 = 1.5 delta11 of Eq. 11 [m].
DELTA11, DELTA12 = 0.03, 0.045
#: Stiffness ratios r11, r12 after the first and the second limit of Eq. 11 [-].
R11, R12 = 0.5, 0.05

# -- Eq. 6 (Section 4.1.1): the table velocity from displacement and acceleration --------------------------------
#: Switching frequency of the complementary filter, omega_c = 1.0 * 2 pi rad/s [Hz].
VELOCITY_SWITCHING_HZ = 1.0

# -- Section 4: the table's inner displacement loop -----------------------------------------------------------
#: Inner PID C_i(s) = (0.25 s^2 + 5.2 s + 20) / (0.01 s^2 + s): numerator and denominator, descending powers of s.
INNER_PID_NUM, INNER_PID_DEN = (0.25, 5.2, 20.0), (0.01, 1.0, 0.0)
#: Corner of the first-order filter 50 * 2 pi / (s + 50 * 2 pi) on the displacement error [Hz].
INNER_ERROR_FILTER_HZ = 50.0

# -- Section 3.1: the controller (Eq. 7-10) ----------------------------------------------------------------------
#: Band of the nonlinear-signal feedback filter F_sigma [Hz].
FEEDBACK_BAND_HZ = (0.2, 20.0)

# -- Section 4.2 and Eq. 17: the table carrying the steel structure ----------------------------------------------
#: Table mass, damping and stiffness under the steel structure [kg], [N s/m], [N/m].
ACTUAL_TABLE_M0, ACTUAL_TABLE_C0, ACTUAL_TABLE_K0 = 250.0, 4.15e3, 69.09e3
#: The steel structure's mass, damping and stiffness [kg], [N s/m], [N/m].
ACTUAL_STRUCTURE_M1, ACTUAL_STRUCTURE_C1, ACTUAL_STRUCTURE_K1 = 200.0, 120.0, 43.0e3
