# A yielding 3-storey shear building sized for the paper's table (docs/structures.md):
# 240 kg in all, elastic modes 2.45 / 6.26 / 9.01 Hz, 2.1 % damping in the first mode (storey dashpots,
# stiffness-proportional), bilinear storeys (10 % post-yield stiffness) that stay elastic at 50 % of JMA Kobe NS
# and yield at 80 %. shear3_opensees.py is the same building in OpenSeesPy.
kind: shear_building
description: yielding 3-storey shear building (bilinear storeys)
damping: storey
storeys:        # bottom up; mass [kg] of the floor above, stiffness [N/m], damping [N s/m], yield_drift [m]
  - {mass: 90.0, stiffness: 100000.0, damping: 270.0, law: bilinear, yield_drift: 0.030, alpha: 0.1}
  - {mass: 80.0, stiffness: 85000.0, damping: 230.0, law: bilinear, yield_drift: 0.030, alpha: 0.1}
  - {mass: 70.0, stiffness: 70000.0, damping: 190.0, law: bilinear, yield_drift: 0.020, alpha: 0.1}
