# Storey-by-storey response of the numerical structure to TableState(step), every storey_every steps (a
# multi-storey or OpenSees structure; numerical_structure's parameter storey_every).

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
uint64 step                 # step of the TableState this answers [-]
float64[] drift             # drift of every storey, bottom up: floor minus the floor below (storey 1: the table) [m]
float64[] shear             # shear of every storey, V_i = -sum_{j >= i} m_j a_j (V_1 = the base shear f_d) [N]
float64[] floor_acceleration  # absolute acceleration of every floor, bottom up [m/s^2]
