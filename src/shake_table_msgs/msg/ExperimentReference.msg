# The run's reference, written once into the bag by the recorder: built from the run's parameters exactly as the
# scorer builds it (ground_motion.reference), so that a bag is scored without its controller's messages.
# Bag-only: no node publishes it.

uint32 run                   # run tag: CRC-32 of the run id (ExperimentStatus.run_id)
string source                # what it was made of: the record (or "synthetic"), amplitude and window
float64 dt                   # step [s]
float64[] acceleration       # reference acceleration r''[k] of steps 0, 1, ... [m/s^2]; zero beyond its end
