"""Fault injection into the node processes that ``shake-table run`` starts (tests only).

A test puts this directory first on ``PYTHONPATH`` and sets ``SHAKE_TABLE_FAULT=<fault>:<node>``; every Python
process it starts then imports this module at start-up (``site`` imports ``sitecustomize``), and the process that
holds the node gets the fault when the node's module is imported - whatever launch runs it:

``die-at-start``
    the node's constructor raises ``OSError`` (an unexpected error: a traceback and exit status 1) before the run
    has started;
``hang-in-shutdown``
    the node's ``destroy_node`` (the teardown, after a recorder has finalised its bag) blocks for an hour;
``never-done``
    the node never reports that it is done, so its process stays up after the run;
``slow-import``
    importing the node's module takes 30 s (a process still starting up): the plant waits for the node (WAITING)
    all that time;
``slow-recorder``
    (node ``recorder``) every table state takes 1 ms to write: a recorder slower than a lockstep run;
``slow-publish``
    (node ``table_plant``) from step 300 on every state publish costs 1.5 ms of CPU, as each did once a SIGKILLed
    reader's shared-memory port had filled: the wall clock falls behind its schedule for good.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import os
import sys
import time

_MODULES = {'table_plant': ('table_plant.node', 'TablePlantNode'),
            'numerical_structure': ('numerical_structure.node', 'NumericalStructureNode'),
            'nsbc_controller': ('nsbc_controller.node', 'NSBCControllerNode'),
            'scorer': ('metrics.scorer_node', 'ScorerNode'),
            'recorder': ('metrics.recorder_node', 'RecorderNode')}


def _inject(cls, fault: str) -> None:
    if fault == 'die-at-start':
        def __init__(self, *args, **kwargs):
            raise OSError(f'injected fault: {cls.__name__} cannot start')
        cls.__init__ = __init__
    elif fault == 'hang-in-shutdown':
        original = cls.destroy_node

        def destroy_node(self):
            original(self)
            print(f'injected fault: {cls.__name__} hangs in its shutdown', file=sys.stderr, flush=True)
            time.sleep(3600)
        cls.destroy_node = destroy_node
    elif fault == 'never-done':
        cls.done = property(lambda self: False, lambda self, value: None)
    elif fault == 'slow-import':
        pass                                    # done in exec_module, before the module runs
    elif fault == 'slow-recorder':
        from rosbags.rosbag2 import Writer
        write = Writer.write

        def slow_write(self, connection, timestamp, data):
            if connection.topic == '/table/state':
                time.sleep(0.001)
            return write(self, connection, timestamp, data)
        Writer.write = slow_write
    elif fault == 'slow-publish':
        publish = cls._publish_state

        def slow_publish(self, rec):
            if rec.step >= 300:
                end = time.perf_counter() + 1.5e-3
                while time.perf_counter() < end:
                    pass
            publish(self, rec)
        cls._publish_state = slow_publish
    else:
        raise ValueError(f'SHAKE_TABLE_FAULT: unknown fault {fault!r}')


class _Finder(importlib.abc.MetaPathFinder):
    def __init__(self, module: str, cls: str, fault: str) -> None:
        self.module, self.cls, self.fault = module, cls, fault

    def find_spec(self, name, path, target=None):
        if name != self.module:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        execute = spec.loader.exec_module

        def exec_module(module):
            if self.fault == 'slow-import':
                time.sleep(30.0)
            execute(module)
            _inject(getattr(module, self.cls), self.fault)
        spec.loader.exec_module = exec_module
        return spec


_spec = os.environ.get('SHAKE_TABLE_FAULT', '')
if _spec:
    _fault, _, _node = _spec.partition(':')
    sys.meta_path.insert(0, _Finder(*_MODULES[_node], _fault))
