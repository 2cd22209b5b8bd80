# Control input computed by nsbc_controller in answer to TableState(step), applied by the plant at step + 1.
# u = K_r r'' + K_sigma sigma'' (paper Eq. 14); IBC is the case K_sigma = 0.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
std_msgs/Header header
uint64 step                     # step of the TableState this command answers [-]
float64 command                 # total control input u for the next step [m]
float64 reference_acceleration  # reference acceleration r'' at step `step` [m/s^2]
float64 feedforward             # feed-forward part K_r r'' [m]
float64 feedback                # nonlinear-signal feedback part K_sigma sigma'' [m]
float64 model_acceleration      # linear-model acceleration ybar0'' = Gbar0a e^{-taubar s} u at step `step` [m/s^2]
float64 nonlinear_signal        # sigma'' = y0''(measured) - ybar0'' at step `step` [m/s^2]
float64 next_feedforward        # K_r r'' for step + 2: with `feedback` it stands in for the next answer if that is late [m]
float64 measured_acceleration   # y0''[k] of the TableState answered, echoed so the scorer needs one topic [m/s^2]
