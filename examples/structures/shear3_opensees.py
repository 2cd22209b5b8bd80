"""The yielding 3-storey shear building of shear3.yaml, in OpenSeesPy (docs/structures.md).

shake-table simulate --mode nde --structure-model examples/structures/shear3_opensees.py ...

A 1-D model: the base node 0 on the table and one node per floor, each storey a zeroLength element whose
material is the bilinear storey spring (Steel01 without isotropic hardening: slope k up to the yield drift, then
alpha k) in parallel with the storey dashpot (Viscous).
"""

# bottom up: floor mass [kg], storey stiffness [N/m], dashpot [N s/m], yield drift [m]; post-yield ratio alpha
STOREYS = [(90.0, 100000.0, 270.0, 0.030),
           (80.0, 85000.0, 230.0, 0.030),
           (70.0, 70000.0, 190.0, 0.020)]
ALPHA = 0.1


def build_model(ops):
    """Nodes 0 (base) .. 3 (roof); storey i joins node i - 1 to node i."""
    ops.model('basic', '-ndm', 1, '-ndf', 1)
    ops.node(0, 0.0)
    ops.fix(0, 1)                                  # the base: fixed in the excitation direction
    for i, (mass, k, c, dy) in enumerate(STOREYS, 1):
        ops.node(i, 0.0)
        ops.mass(i, mass)
        ops.uniaxialMaterial('Steel01', 10 * i + 1, k * dy, k, ALPHA)      # Fy = k dy, E0 = k, b = alpha
        ops.uniaxialMaterial('Viscous', 10 * i + 2, c, 1.0)
        ops.uniaxialMaterial('Parallel', 10 * i, 10 * i + 1, 10 * i + 2)
        ops.element('zeroLength', i, i - 1, i, '-mat', 10 * i, '-dir', 1)
    return {'base_nodes': [0], 'dof': 1, 'floor_nodes': [1, 2, 3]}
