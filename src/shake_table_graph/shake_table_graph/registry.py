"""The nodes of the NDE graph: one table that the launcher, ``compose``, ``scripts/run-node`` and the tests read.

Each node is an importable ``Node`` subclass with a ``main()`` (``ros2 run PACKAGE EXECUTABLE``); the classes are
imported only when a node is created, so reading the registry costs nothing.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph.

    ``name`` is its node name and its key in the parameter YAML; ``nice`` the priority the launcher gives its
    process where it may: the 1 kHz loop highest; the recorder and scorer below it but above the lab PC's other
    work (nice 0), so that a busy PC cannot starve them for longer than their 1 s queues hold - the plant's
    ``progress_timeout`` (docs/reliability.md "A lab PC is not idle"). SCHED_FIFO was rejected
    (docs/architecture.md "Processes").
    """

    name: str
    package: str
    executable: str
    module: str
    cls: str
    nice: int
    optional: bool = False       # not part of every run (the live view: shake-table run --live)

    def node_class(self):
        """The Node subclass (imported now)."""
        return getattr(importlib.import_module(self.module), self.cls)


#: Every node, in the order the launcher starts them (the recorder first, the plant last).
NODES = (NodeSpec('recorder', 'metrics', 'recorder', 'metrics.recorder_node', 'RecorderNode', -5),
         NodeSpec('scorer', 'metrics', 'scorer', 'metrics.scorer_node', 'ScorerNode', -5),
         NodeSpec('live', 'metrics', 'live', 'metrics.live_node', 'LiveNode', -5, optional=True),
         NodeSpec('numerical_structure', 'numerical_structure', 'numerical_structure', 'numerical_structure.node',
                  'NumericalStructureNode', -12),
         NodeSpec('nsbc_controller', 'nsbc_controller', 'nsbc_controller', 'nsbc_controller.node',
                  'NSBCControllerNode', -12),
         NodeSpec('table_plant', 'table_plant', 'table_plant', 'table_plant.node', 'TablePlantNode', -15))
BY_NAME = {spec.name: spec for spec in NODES}
#: The nodes of every run (without the optional ones).
RUN_NODES = tuple(spec.name for spec in NODES if not spec.optional)
#: ``--launch grouped``: the 1 kHz loop in one process, the metrics nodes in another (created in this order;
#: a group takes the priority of its first node). ``live`` runs only with ``shake-table run --live``. A controller
#: of the user's answers from a process of its own, started by the controller node
#: (``nsbc_controller.controller_process``): its code never runs in the plant's thread.
GROUPS = {'loop': ('table_plant', 'nsbc_controller', 'numerical_structure'),
          'metrics': ('recorder', 'scorer', 'live')}


#: The nodes a run may leave to the user to start (``shake-table run --external``), on this machine or another:
#: they answer the plant's state, which waits for them and stands in for, and ends the run on, a late or lost
#: answer as for its own. The plant holds the table, the recorder writes the bag the summary is made from, the
#: scorer and the live view follow the run from the metrics process: those run where ``shake-table run`` runs.
EXTERNAL_CAPABLE = ('numerical_structure', 'nsbc_controller')
#: The short names ``--external`` takes beside the registry's.
EXTERNAL_ALIASES = {'structure': 'numerical_structure', 'controller': 'nsbc_controller'}


def external_nodes(text: str) -> tuple[str, ...]:
    """The registry names of ``--external NODE[,NODE]`` (``structure`` and ``controller`` for short), in the
    registry's order.

    Raises
    ------
    ValueError
        A name that is not a node, or a node that cannot be external (the message lists the ones that can).
    """
    names = []
    for part in text.split(','):
        name = EXTERNAL_ALIASES.get(part.strip(), part.strip())
        if not name:
            continue
        if name not in EXTERNAL_CAPABLE:
            why = (f'{name} runs where shake-table run runs (the plant holds the table, the recorder writes the '
                   'bag the summary is made from, the scorer and the live view are in the metrics process)'
                   if name in BY_NAME else f'there is no node {name!r}')
            raise ValueError(f'--external {text}: {why}; a node started by you is one of '
                             f'{", ".join(EXTERNAL_CAPABLE)} (or {", ".join(EXTERNAL_ALIASES)})')
        names.append(name)
    if not names:
        raise ValueError(f'--external {text!r} names no node; give one or more of {", ".join(EXTERNAL_CAPABLE)}')
    return tuple(n for n in EXTERNAL_CAPABLE if n in names)


def spec(name: str) -> NodeSpec:
    """The node called ``name``.

    Raises
    ------
    KeyError
        No node of the graph has that name (the message lists the names).
    """
    try:
        return BY_NAME[name]
    except KeyError:
        raise KeyError(f'no node {name!r} in the graph (nodes: {", ".join(BY_NAME)})') from None


def create(name: str, context):
    """Instantiate the node called ``name`` in ``context``."""
    return spec(name).node_class()(context=context)


def usage() -> str:
    """The nodes as ``scripts/run-node`` takes them (``PACKAGE EXECUTABLE``), one per line."""
    return '\n'.join(f'  {s.package} {s.executable}' for s in NODES)


if __name__ == '__main__':
    print(usage())
