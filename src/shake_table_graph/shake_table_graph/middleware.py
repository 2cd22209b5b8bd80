"""The middleware's settings of the graph: the Fast DDS profile every process of the graph uses.

rmw_fastrtps reads a Fast DDS XML profile from the file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the
process's first participant is created; the ROS QoS of each topic (reliability, history, durability) is applied
on top of it, so the profile holds only what ROS does not set. The graph's (``fastdds_profile.xml``, next to this
module) sets the writers' NACK suppression: why, and what it gives, is in the file and in docs/performance.md.

A profile the user has chosen (either variable set, Fast DDS 2 or 3 spelling) is left as it is: to keep the
graph's setting, copy its ``<times>`` element into that profile's default data writer.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: The graph's Fast DDS profile.
PROFILE = Path(__file__).with_name('fastdds_profile.xml')
#: The variables Fast DDS reads the profile file from (Fast DDS 2, as in Jazzy; Fast DDS 3).
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def use_graph_profile(environ: MutableMapping[str, str] | None = None) -> str:
    """Point Fast DDS at the graph's profile unless a profile is set already; return the file in use.

    Parameters
    ----------
    environ : mapping, optional
        The environment to set (``os.environ`` by default: call it before the process's first ``rclpy.init``;
        a child process inherits it).

    Returns
    -------
    str
        The profile file Fast DDS will read: the user's, or :data:`PROFILE`.
    """
    environ = os.environ if environ is None else environ
    for name in PROFILE_VARIABLES:
        if environ.get(name):
            return environ[name]
    environ[PROFILE_VARIABLES[0]] = str(PROFILE)
    return str(PROFILE)
