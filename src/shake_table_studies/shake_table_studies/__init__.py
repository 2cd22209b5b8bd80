"""Campaigns, studies and reports of the NDE lab: the paper's tables and YAML matrices on dask.distributed,
robustness, delay and record studies with their figures, the system identification workflow and the HTML report.
"""
