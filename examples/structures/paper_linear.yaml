# The paper's linear SDOF structure (Enokida et al. 2022, Section 3.1): 200 kg, 2.17 Hz, 1 % damping.
# The same structure as --structure linear, as a built-in kind (docs/structures.md).
kind: sdof
description: the paper's linear SDOF (Section 3.1)
m1: 200.0          # mass [kg]
c1: 54.54          # damping [N s/m]
k1: 37180.0        # stiffness [N/m]
spring: linear
