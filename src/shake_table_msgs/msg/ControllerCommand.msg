# The controller's answer to TableState(step), applied by the plant at step + 1: what every controller can give.
# NSBC's u = K_r r'' + K_sigma sigma'' (paper Eq. 14) is command = feedforward + feedback; IBC is feedback = 0.
# The controller's own signals (NSBC's model acceleration and nonlinear signal sigma'', or those of a controller
# of the user's) are in `diagnostics`, named by the run's ControllerSignals message (/controller/signals).
# Nothing here is scored: the scorer scores the table's acceleration (TableState) against the run's reference.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
std_msgs/Header header
uint64 step                 # step of the TableState this command answers [-]
float64 command             # total control input u for the next step [m]
float64 feedforward         # feed-forward part (NSBC/IBC: K_r r'') [m]
float64 feedback            # feedback part (NSBC: K_sigma sigma'') [m]
float64[] diagnostics       # the controller's own signals of step `step`, in the order of ControllerSignals.names
# After the sequence, so that the message does not end in one: Fast CDR pads an empty sequence for its elements,
# rosbags does not - and refuses such a message as the wrong size.
float64 next_feedforward    # the feed-forward of step + 2: with `feedback` it stands in for a late next answer [m]
