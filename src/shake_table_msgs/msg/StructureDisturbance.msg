# Response of the numerical structure to TableState(step), fed back to the table as a disturbance
# (paper Eq. 5): u_d = f_d / k0b.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
std_msgs/Header header
uint64 step                 # step of the TableState this answers [-]
float64 disturbance         # disturbance signal u_d = f_d / k0b for the next step [m]
float64 force               # structural force on the table f_d = f_c + f_k [N]
float64 drift               # structural drift delta = y1 - y0 [m]
float64 restoring_force     # spring restoring force f_k(delta) (Eq. 11 when nonlinear) [N]
float64 table_velocity      # table velocity estimated by the Eq. 6 fusion of displacement and acceleration [m/s]
