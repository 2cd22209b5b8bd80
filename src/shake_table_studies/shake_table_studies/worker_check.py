"""What a Dask worker must be able to do for a campaign: checked once, before any case (engine.check_workers).

This module is sent to the workers by value (cloudpickle), so it imports nothing of the project at its top.
"""

from __future__ import annotations


def project_importable() -> str:
    """On a worker: '' when the project's packages import there, else why not."""
    try:
        import shake_table_experiment.simulation  # noqa: F401 - what every case runs, on the cores
        import shake_table_studies  # noqa: F401 - where its task (campaign.run_one) comes from
    except ImportError as err:
        return f'{type(err).__name__}: {err}'
    return ''
