# Life cycle of one experiment run, published by table_plant (latched, transient local).

uint8 WAITING = 0           # nodes started, waiting for peers
uint8 RUNNING = 1           # the clock is ticking
uint8 FINISHED = 2          # the reference is exhausted, normal end
uint8 ABORTED = 3           # stopped by an interlock, a watchdog or a signal (after the ramp to neutral)
uint8 STOPPING = 4          # an interlock tripped: the answers are no longer applied, the table ramps to neutral

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
string run_id               # the run's identity (shake-table run: a time stamp and a random suffix)
std_msgs/Header header
uint8 state                 # one of the constants above
string reason               # human-readable reason (empty while running)
uint64 step                 # step at which the state was entered; ABORTED: the step that tripped [-]
uint64 total_steps          # number of steps the run is planned to take [-]
