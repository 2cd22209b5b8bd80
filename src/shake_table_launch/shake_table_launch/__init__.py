"""The graph launch of the NDE lab: a case to the nodes' parameters, the nodes started grouped, composed or one per
process, the supervisor's bounded waits, the run summary and exit statuses from the bag, the parameter
reference.
"""
