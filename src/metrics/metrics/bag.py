"""rosbag2 typestore for this project's messages, built from its own ``.msg`` files (no ROS install needed)."""

from __future__ import annotations

from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from metrics.errors import BagError

MSG_PACKAGE = 'shake_table_msgs'
MESSAGE_TYPES = ('TableState', 'ControllerCommand', 'StructureDisturbance', 'ExperimentStatus', 'Score',
                 'RunProgress', 'StoreyResponse', 'NodeFault')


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
