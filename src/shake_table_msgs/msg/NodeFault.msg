# A node of the run cannot go on (a structure model's analysis did not converge): table_plant trips its interlock
# on it, ramps the table to neutral and ends the run ABORTED with this reason.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
string node                 # the node that failed (numerical_structure)
uint64 step                 # step of the TableState it could not answer [-]
string reason               # what failed, naming the file and the step
