# State of the shake table after step `step`, published by table_plant once per control period (1 ms).
# Measured quantities carry the sensor model (noise, 1 ms hold); `command` and `disturbance` are what the
# plant applied during this step.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
std_msgs/Header header      # stamp: wall time at which the step was published; frame_id: "table"
uint64 step                 # control step index k (0-based); t = k * period
float64 displacement        # measured table displacement y0 [m]
float64 acceleration        # measured table acceleration y0'' [m/s^2]
float64 command             # control input u applied to the displacement loop during this step [m]
float64 disturbance         # NDE disturbance u_d = f_d / k0b applied during this step [m]
float64 structure_force     # force f_d of a structure mounted on the plant (mounted mode) [N], 0 in NDE mode
float64 structure_drift     # drift y1 - y0 of the mounted structure [m], 0 in NDE mode
float64 structure_restoring_force  # restoring force f_k of the mounted structure [N], 0 in NDE mode
uint32 late_answers         # answers (command or disturbance) for this step that had not arrived in time [-]
bool interlocked            # true while the interlock drives the table (the ramp to neutral after an abort)
