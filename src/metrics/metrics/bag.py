"""rosbag2 typestore for this project's messages, built from its own ``.msg`` files (no ROS install needed)."""

from __future__ import annotations

from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from metrics.errors import BagError

MSG_PACKAGE = 'shake_table_msgs'
MESSAGE_TYPES = ('TableState', 'ControllerCommand', 'StructureDisturbance', 'ExperimentStatus', 'Score',
                 'RunProgress', 'StoreyResponse', 'NodeFault', 'ExperimentReference', 'ControllerSignals')


def find_msg_dir() -> Path:
    """Directory of the ``.msg`` files: the installed share dir when ament knows it, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        installed = Path(get_package_share_directory(MSG_PACKAGE)) / 'msg'
        if installed.is_dir():
            return installed
    except (ImportError, LookupError, ValueError):
        pass
    source = Path(__file__).resolve().parents[2] / MSG_PACKAGE / 'msg'
    if source.is_dir():
        return source
    raise BagError(f'cannot find the .msg files of {MSG_PACKAGE} (installed share dir or src/{MSG_PACKAGE}/msg)')


def project_typestore(msg_dir: Path | None = None):
    """A rosbags typestore (ROS 2 Jazzy) with every message of ``shake_table_msgs`` registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = msg_dir or find_msg_dir()
    types: dict = {}
    for name in MESSAGE_TYPES:
        path = folder / f'{name}.msg'
        try:
            types.update(get_types_from_msg(path.read_text(), f'{MSG_PACKAGE}/msg/{name}'))
        except OSError as err:
            raise BagError(f'cannot read message definition {path}: {err}') from err
    store.register(types)
    return store


def flush_chunk(writer) -> int:
    """Close the pending MCAP chunk of an open rosbags ``Writer`` and push it to the file; return the file size.

    A recorder killed hard then loses nothing written before the call (:mod:`metrics.recovery` reads the complete
    chunks back). rosbags' writer has no public flush, so this is the one place that uses its MCAP storage's
    ``chunk``, ``close_chunk()`` and ``bio`` (rosbags 0.11); ``test_recovery.py`` fails here first if a rosbags
    release changes them. Writing the MCAP with the ``mcap`` library instead (it has a public ``flush``) would mean
    writing rosbag2's ``metadata.yaml`` by hand, or rewriting every message through rosbags at the end of each run.
    """
    storage = writer.storage
    if storage is None:
        return 0
    if storage.chunk.msgs:
        storage.close_chunk()
        storage.bio.flush()
    return storage.bio.tell()


#: What a run's bag takes on disk per step of the run [bytes], by mode: every per-step topic, the progress and
#: diagnostics, MCAP's records and chunk indexes. Measured on 20 s runs of the default case (2026-12-18: NDE 433.9
#: lockstep and 434.8 wall clock, mounted 303.1; docs/reliability.md "A full disk"); the estimate adds a margin.
#: The run's reference in the bag (``ExperimentReference``, since) adds 8 bytes a step of reference: within it.
BAG_BYTES_PER_STEP = {'nde': 435, 'mounted': 305}
#: ... and per ``StoreyResponse`` sample and storey (shear3.yaml, 3 storeys every 10 steps: 16.4 bytes per step
#: more than the SDOF's, 55 per storey and sample).
BAG_BYTES_PER_STOREY_SAMPLE = 60
#: The margin of :func:`estimate_bag_bytes` over the measured sizes, and what a bag takes whatever its length
#: (the last chunk, up to 1 MiB, metadata and schemas) [bytes].
BAG_MARGIN, BAG_FIXED_BYTES = 1.2, 1_000_000


def estimate_bag_bytes(steps: int, mode: str, storeys: int = 0, storey_every: int = 0) -> int:
    """The disk space a run of ``steps`` steps needs for its bag (an upper estimate) [bytes].

    Parameters
    ----------
    steps : int
        Steps of the run, its ramp to neutral included.
    mode : str
        ``nde`` (with the structure's disturbances) or ``mounted``/``bare``.
    storeys, storey_every : int
        A structure file's storeys and how often their response is published (0: none).
    """
    per_step = BAG_BYTES_PER_STEP['nde' if mode == 'nde' else 'mounted']
    storey = BAG_BYTES_PER_STOREY_SAMPLE * storeys * (steps // storey_every) if storeys and storey_every else 0
    return int(BAG_MARGIN * (per_step * steps + storey)) + BAG_FIXED_BYTES
