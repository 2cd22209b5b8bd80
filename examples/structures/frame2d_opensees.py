"""A 3-storey, 3-bay steel-like 2-D frame in OpenSeesPy: 12 nodes x 3 DOF = 36 DOF (docs/structures.md).

Elastic beam-columns (a frame to time the analysis with, bench/structure_step.py); floor masses lumped at the
beam-column joints in the excitation direction; the four column bases fixed (the project frees them in DOF 1
and imposes the table displacement). Sized for the table: 240 kg in all, first mode about 2.4 Hz.
"""

BAYS, STOREYS = 3, 3
BAY, HEIGHT = 0.6, 0.5                      # bay width, storey height [m]
FLOOR_MASS = 80.0                           # per floor [kg]
E = 2.0e11                                  # [Pa]
COLUMN = (2.0e-4, 1.25e-9)                 # area [m^2], second moment [m^4]
BEAM = (4.0e-4, 4.0e-8)


def build_model(ops):
    """Node 10 * level + line; columns on lines 0..BAYS, beams on levels 1..STOREYS."""
    ops.model('basic', '-ndm', 2, '-ndf', 3)
    for level in range(STOREYS + 1):
        for line in range(BAYS + 1):
            tag = 10 * level + line
            ops.node(tag, line * BAY, level * HEIGHT)
            if level == 0:
                ops.fix(tag, 1, 1, 1)
            else:
                ops.mass(tag, FLOOR_MASS / (BAYS + 1), 0.0, 0.0)
    ops.geomTransf('Linear', 1)
    element = 1
    for level in range(1, STOREYS + 1):
        for line in range(BAYS + 1):
            ops.element('elasticBeamColumn', element, 10 * (level - 1) + line, 10 * level + line, COLUMN[0], E,
                        COLUMN[1], 1)
            element += 1
        for line in range(BAYS):
            ops.element('elasticBeamColumn', element, 10 * level + line, 10 * level + line + 1, BEAM[0], E,
                        BEAM[1], 1)
            element += 1
    ops.rayleigh(0.0, 0.0, 0.0013, 0.0)        # stiffness-proportional (initial): ~1 % in the first mode
    return {'base_nodes': [line for line in range(BAYS + 1)], 'dof': 1,
            'floor_nodes': [10 * level for level in range(1, STOREYS + 1)]}
