"""The nodes' parameters for a case: what the launcher writes into ``params.yaml``.

One YAML file keyed ``node_name: ros__parameters:`` (ros2/rclpy's format), with the run's identity ``run_id`` for
every node; the names and ranges are those the nodes declare (docs/parameters.md lists them).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import yaml

from nsbc_controller.registry import answering_name, display_name, is_builtin, is_external, is_file

from shake_table_experiment.case import Case
from shake_table_graph.schema import parameter_values
from table_plant.safety import diagnostic_limit_text, is_diagnostic


def _structure_parameters(case: Case) -> dict:
    s = case.structure_model
    return {'structure': case.structure, **parameter_values(s), **parameter_values(s.trilinear)}


def safety_parameters(case: Case) -> dict:
    """The plant's interlock parameters for ``case`` (``table_plant.node.declare_safety``)."""
    sf = case.safety
    out: dict = parameter_values(sf)
    diagnostic = []
    for name, limit in sf.limits.items():
        if is_diagnostic(name):
            diagnostic.append(diagnostic_limit_text(limit))
            continue
        out[f'limit_{name}'] = float(limit.bound)
        out[f'limit_{name}_action'] = limit.action
    out['diagnostic_limits'] = diagnostic or ['']
    return out


def graph_parameters(case: Case, clock: str, steps: int, bag_path: Path, peer_timeout: float = 30.0,
                     table_backend: str = 'simulated', target: str = '127.0.0.1:9870', run_id: str = '',
                     live: int | None = None, live_decimation: int = 1, live_host: str = '127.0.0.1') -> dict:
    """Parameters of every node for ``case`` (the same physics as the offline simulation).

    With ``table_backend='udp'`` the plant drives the target at ``target`` instead of its model; the table's
    physics are then the target's. ``run_id`` binds every node to the run ("" = the nodes bind to the first
    plant they see waiting, as when started by hand).
    """
    noise = case.noise
    t = case.table
    # ``live``: the WebSocket port of the live node (metrics.live_node), None = no live view; it serves every
    # ``live_decimation``-th step of the per-step topics
    plant = {'mode': case.mode, 'clock': clock, 'steps': steps, **parameter_values(t), 'stroke': case.stroke,
             'substeps': case.substeps,
             'noise_displacement_std': noise.displacement_std if noise else 0.0,
             'noise_acceleration_std': noise.acceleration_std if noise else 0.0,
             'noise_seed': noise.seed if noise else 0, 'peer_timeout': peer_timeout,
             'state_subscribers': 4 if case.mode == 'nde' else 3,
             # the messages name the controller that runs ('' = an external node: by its own name)
             'controller_name': '' if is_external(case.controller) else answering_name(case.controller)}
    plant.update(safety_parameters(case))
    plant.update({'table_backend': table_backend, 'target': target})
    if case.mode == 'mounted':
        plant.update(_structure_parameters(case))
        plant['structure_model'] = _absolute(case.structure_file)
        plant['storey_every'] = case.storey_every
    st = case.controller_settings
    scored = case.playback is None           # an identification plays a command back: it has no reference
    reference = case.reference_spec()     # the same reference for the controller, the scorer and the recorder
    controller = {**parameter_values(st), **reference.parameters(),
                  'feedback_low_hz': st.feedback_band_hz[0], 'feedback_high_hz': st.feedback_band_hz[1],
                  'command_limit': min(case.safety.limits['command'].bound, case.stroke)}
    if case.model_tf is not None:
        controller['model_num'] = [float(v) for v in case.model_tf[0]]
        controller['model_den'] = [float(v) for v in case.model_tf[1]]
    else:
        controller.update(parameter_values(case.controller_model))
    if case.playback is not None:
        controller['playback'] = str(case.playback)
    if not is_builtin(case.controller):
        if is_file(case.controller):         # the node may start in another directory
            controller['controller'] = str(Path(case.controller).resolve())
        controller['mode'] = case.mode
        controller['controller_params'] = json.dumps(dict(case.controller_params))
    params = {'table_plant': plant, 'nsbc_controller': controller,
              'scorer': {'controller': display_name(case.controller), **reference.parameters(), 'scored': scored},
              'recorder': {'bag_path': str(bag_path), 'mode': 'nde' if case.mode == 'nde' else 'mounted',
                           **reference.parameters(), 'scored': scored}}
    if case.mode == 'nde':
        structure = _structure_parameters(case)
        structure.update({'k0b': t.k0, 'velocity_switching_hz': case.velocity_switching_hz,
                          'substeps': case.substeps, 'structure_model': _absolute(case.structure_file),
                          'storey_every': case.storey_every})
        params['numerical_structure'] = structure
    if live is not None:
        params['live'] = {'port': int(live), 'host': live_host, 'decimation': int(live_decimation),
                          **reference.parameters()}
    if run_id:
        for values in params.values():
            values['run_id'] = run_id
    return params


def _absolute(path: str | None) -> str:
    """A file parameter as an absolute path ('' for none): a node may be started in another directory."""
    return str(Path(path).resolve()) if path else ''


def write_params(params: dict, path: Path) -> None:
    """Write ``params`` (node name -> parameters) as a ROS 2 parameter file, whole or not at all: it is written
    beside and renamed into place, so that a reader of the run directory (an external node, a test waiting for the
    run) never reads it half-written."""
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(yaml.safe_dump({name: {'ros__parameters': p} for name, p in params.items()}, sort_keys=False))
    os.replace(tmp, path)
