# Control accuracy of a run (paper Eq. 12), published by the metrics scorer.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
std_msgs/Header header
float64 s_t                 # time-domain similarity S_t [%]
float64 s_f                 # Fourier-amplitude similarity S_f over 0.01-20 Hz [%]
uint64 samples              # samples scored [-]
string controller           # controller name, e.g. "ibc" or "nsbc"
