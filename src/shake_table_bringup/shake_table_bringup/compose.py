"""Run several of the graph's nodes composed in one process (like rclcpp's component container).

    python -m shake_table_bringup.compose NODE [NODE ...] --ros-args --params-file FILE

NODE is a node name of the graph (table_plant, numerical_structure, nsbc_controller, scorer, recorder). The
launcher uses it for ``--launch grouped``: the three nodes of the 1 kHz loop in one process, the recorder and
the scorer in another.
"""

from __future__ import annotations

import importlib
import sys

from metrics.node_main import run_nodes

NODE_CLASSES = {'table_plant': ('table_plant.node', 'TablePlantNode'),
                'numerical_structure': ('numerical_structure.node', 'NumericalStructureNode'),
                'nsbc_controller': ('nsbc_controller.node', 'NSBCControllerNode'),
                'scorer': ('metrics.scorer_node', 'ScorerNode'),
                'recorder': ('metrics.recorder_node', 'RecorderNode')}


def node_class(name: str):
    """The Node subclass of the node called ``name``."""
    module, cls = NODE_CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def create(name: str, context):
    """Instantiate the node called ``name`` in ``context``."""
    return node_class(name)(context=context)


def main(argv: list[str] | None = None) -> int:
    """Compose the named nodes; exit 0 after a normal run, like each node's own main()."""
    argv = list(sys.argv[1:] if argv is None else argv)
    names = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    unknown = [n for n in names if n not in NODE_CLASSES]
    if not names or unknown:
        print(f'usage: python -m shake_table_bringup.compose NODE... --ros-args ...; nodes: {", ".join(NODE_CLASSES)}'
              + (f' (unknown: {", ".join(unknown)})' if unknown else ''), file=sys.stderr)
        return 2
    return run_nodes([node_class(n) for n in names], argv)


if __name__ == '__main__':
    sys.exit(main())
