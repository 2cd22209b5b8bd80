"""The paper's linear SDOF structure (Section 3.1) as an OpenSeesPy model: 200 kg, 2.17 Hz, 1 % damping.

shake-table simulate --structure-model examples/structures/paper_linear_opensees.py --mode nde

build_model(ops) builds the model; the project adds the excitation (the table displacement imposed on the base
node), the integrator and the analysis, and steps it every 1 ms (docs/structures.md).
"""

M1 = 200.0         # mass [kg]
C1 = 54.54         # damping [N s/m]
K1 = 37180.0       # stiffness [N/m]


def build_model(ops):
    """Base node 1 on the table, mass node 2; one zeroLength element: a spring and a dashpot in parallel."""
    ops.model('basic', '-ndm', 1, '-ndf', 1)
    ops.node(1, 0.0)
    ops.node(2, 0.0)
    ops.fix(1, 1)                        # the base: fixed in the excitation direction
    ops.mass(2, M1)
    ops.uniaxialMaterial('Elastic', 1, K1)
    ops.uniaxialMaterial('Viscous', 2, C1, 1.0)
    ops.uniaxialMaterial('Parallel', 3, 1, 2)
    ops.element('zeroLength', 1, 1, 2, '-mat', 3, '-dir', 1)
    return {'base_nodes': [1], 'dof': 1, 'floor_nodes': [2]}
