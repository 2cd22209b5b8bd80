"""The experiment of the NDE lab: the case (what one run is), its pre-flight, the offline simulation with its
compiled step loop, the run and campaign directories, the ROS domain lock and the printed summaries.
"""
