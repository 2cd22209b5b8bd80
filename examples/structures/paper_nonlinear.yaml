# The paper's nonlinear SDOF structure (Section 3.1): the trilinear spring of Eq. 11.
# The same structure as --structure nonlinear, as a built-in kind (docs/structures.md).
kind: sdof
description: the paper's nonlinear SDOF (Section 3.1, Eq. 11)
m1: 200.0          # mass [kg]
c1: 54.54          # damping [N s/m]
k1: 37180.0        # initial stiffness [N/m]
spring: trilinear
delta11: 0.03      # first elastic limit [m]
delta12: 0.045     # second elastic limit [m]
r11: 0.5           # stiffness ratio after delta11 [-]
r12: 0.05          # stiffness ratio after delta12 [-]
