# Progress of a node that must receive every per-step message of the run (recorder, scorer), published every
# 20 ms by that node. In lockstep the plant runs at most a window of steps ahead of the slowest such node, so a
# fast run never overflows its queue; in either clock the plant aborts the run when one falls silent.

uint32 run                  # run tag: CRC-32 of the run id (ExperimentStatus.run_id); other runs' messages are ignored
string node                 # name of the reporting node (recorder, scorer)
uint64 steps                # steps received on every per-step topic it takes: the smallest count [-]
uint64 ignored              # messages of other runs received and ignored [-]
