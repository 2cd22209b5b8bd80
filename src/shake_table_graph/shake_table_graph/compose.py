"""Run several of the graph's nodes composed in one process (like rclcpp's component container).

    python -m shake_table_graph.compose NODE [NODE ...] --ros-args --params-file FILE

NODE is a node name of the graph (:data:`shake_table_graph.registry.NODES`). The launcher uses it for
``--launch grouped``: the three nodes of the 1 kHz loop in one process, the recorder and the scorer in another.
"""

from __future__ import annotations

import sys

from shake_table_graph import intra
from shake_table_graph.registry import BY_NAME
from shake_table_graph.runtime import run_nodes


def main(argv: list[str] | None = None) -> int:
    """Compose the named nodes; exit 0 after a normal run, like each node's own main()."""
    argv = list(sys.argv[1:] if argv is None else argv)
    names = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    unknown = [n for n in names if n not in BY_NAME]
    if not names or unknown:
        print(f'usage: python -m shake_table_graph.compose NODE... --ros-args ...; nodes: {", ".join(BY_NAME)}'
              + (f' (unknown: {", ".join(unknown)})' if unknown else ''), file=sys.stderr)
        return 2
    with intra.composed(names):         # the loop's nodes deliver to each other in the process
        return run_nodes([BY_NAME[n].node_class() for n in names], argv)


if __name__ == '__main__':
    sys.exit(main())
