# NDE of paper Section 4.1: bare table, numerical nonlinear SDOF structure, NSBC, JMA Kobe NS at 100 %.
# Pass to a node with: scripts/run-node <pkg> <exe> --ros-args --params-file src/shake_table_bringup/config/nde_paper.yaml
table_plant:
  ros__parameters:
    rate_hz: 1000.0
    mode: nde
    stroke: 0.3
numerical_structure:
  ros__parameters:
    structure: nonlinear
    m1: 200.0
    c1: 54.54
    k1: 37180.0
    k0b: 313380.0
nsbc_controller:
  ros__parameters:
    controller: nsbc
    record: ""
    amplitude: 1.0
    model_delay: 0.004
recorder:
  ros__parameters:
    bag_path: bag
