"""Every message of shake_table_msgs through rclpy in-process, and through a rosbag2 bag with rosbags."""

from __future__ import annotations

import time

import numpy as np
import pytest

from metrics.bag import MESSAGE_TYPES, MSG_PACKAGE, project_typestore

rclpy = pytest.importorskip('rclpy')
msgs = pytest.importorskip('shake_table_msgs.msg')

SAMPLES = {
    'TableState': dict(run=0xDEADBEEF, step=7, displacement=0.012, acceleration=-3.5, command=0.011, disturbance=0.001,
                       structure_force=0.0, structure_drift=0.0, structure_restoring_force=0.0, late_answers=0,
                       interlocked=False),
    'ControllerCommand': dict(run=0xDEADBEEF, step=7, command=0.02, feedforward=0.019, feedback=0.001,
                              next_feedforward=0.021, diagnostics=[1.4, 0.1]),
    'StructureDisturbance': dict(run=0xDEADBEEF, step=7, disturbance=0.001, force=313.0, drift=0.03, restoring_force=1115.4,
                                 table_velocity=0.2),
    'ExperimentStatus': dict(run=0xDEADBEEF, run_id='20261216-165301-4f2a9c', state=2, reason='reference exhausted', step=40000, total_steps=40000),
    'Score': dict(run=0xDEADBEEF, s_t=99.5, s_f=99.9, samples=40000, controller='nsbc'),
    'RunProgress': dict(run=0xDEADBEEF, node='recorder', steps=1234, ignored=5),
    'StoreyResponse': dict(run=0xDEADBEEF, step=70, drift=[0.03, 0.02, 0.01], shear=[3000.0, 2000.0, 900.0],
                           floor_acceleration=[-4.0, -6.5, -9.0]),
    'NodeFault': dict(run=0xDEADBEEF, node='numerical_structure', step=1500,
                      reason='shear3_opensees.py: the OpenSees analysis did not converge at step 1500'),
    'ControllerSignals': dict(run=0xDEADBEEF, controller='nsbc', names=['model_acceleration', 'nonlinear_signal']),
    'ExperimentReference': dict(run=0xDEADBEEF, source='JMA Kobe NS, amplitude 0.8, window 0-40 s', dt=0.001,
                                acceleration=[0.0, 0.125, -3.5, 8.18]),
}


def build(name: str):
    msg = getattr(msgs, name)()
    for field, value in SAMPLES[name].items():
        setattr(msg, field, value)
    return msg


@pytest.mark.unit
def test_required_field_names_exist():
    # Tools outside the project read bags by these names.
    assert {'step', 'displacement', 'acceleration'} <= set(msgs.TableState.get_fields_and_field_types())
    assert {'step', 'command', 'feedforward', 'feedback', 'diagnostics'} <= set(
        msgs.ControllerCommand.get_fields_and_field_types())
    assert {'names'} <= set(msgs.ControllerSignals.get_fields_and_field_types())
    assert {'dt', 'acceleration'} <= set(msgs.ExperimentReference.get_fields_and_field_types())
    assert {'step', 'disturbance', 'force', 'drift', 'restoring_force'} <= set(
        msgs.StructureDisturbance.get_fields_and_field_types())
    for name in ('TableState', 'ControllerCommand', 'StructureDisturbance'):
        assert getattr(msgs, name).get_fields_and_field_types()['step'] == 'uint64'
    assert msgs.ExperimentStatus.FINISHED != msgs.ExperimentStatus.ABORTED


@pytest.mark.graph
@pytest.mark.parametrize('name', MESSAGE_TYPES)
def test_publish_and_receive_in_process(rclpy_context, name):
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node(f'msg_test_{name.lower()}', context=rclpy_context)
    got = []
    cls = getattr(msgs, name)
    node.create_subscription(cls, f'/test/{name.lower()}', got.append, 10)
    pub = node.create_publisher(cls, f'/test/{name.lower()}', 10)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    deadline = time.monotonic() + 10.0
    while not got and time.monotonic() < deadline:
        pub.publish(build(name))
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    node.destroy_node()
    assert got, f'{name} was not received within 10 s'
    for field, value in SAMPLES[name].items():
        assert getattr(got[0], field) == pytest.approx(value)


@pytest.mark.unit
def test_typestore_registers_every_message():
    store = project_typestore()
    for name in MESSAGE_TYPES:
        assert f'{MSG_PACKAGE}/msg/{name}' in store.types


@pytest.mark.unit
def test_bag_round_trip_of_every_message(tmp_path):
    from rosbags.rosbag2 import Reader, Writer
    store = project_typestore()
    bag = tmp_path / 'bag'
    written = {}
    with Writer(bag, version=9) as writer:
        for i, name in enumerate(MESSAGE_TYPES):
            typename = f'{MSG_PACKAGE}/msg/{name}'
            conn = writer.add_connection(f'/test/{name}', typename, typestore=store)
            cls = store.types[typename]
            # rosbags takes a float64[] as a numpy array
            fields = {k: np.array(v) if isinstance(v, list) and not isinstance(v[0], str) else v
                      for k, v in SAMPLES[name].items()}
            header_cls = store.types['std_msgs/msg/Header']
            stamp_cls = store.types['builtin_interfaces/msg/Time']
            if 'header' in cls.__dataclass_fields__:
                fields_with_header = dict(fields, header=header_cls(stamp=stamp_cls(sec=1, nanosec=i), frame_id='t'))
            else:
                fields_with_header = fields
            msg = cls(**fields_with_header)
            writer.write(conn, 1_000_000_000 + i, store.serialize_cdr(msg, typename))
            written[name] = fields
    with Reader(bag) as reader:
        seen = {}
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            seen[conn.msgtype.rsplit('/', 1)[-1]] = msg
    assert set(seen) == set(MESSAGE_TYPES)
    for name, fields in written.items():
        for field, value in fields.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_allclose(getattr(seen[name], field), value)
            else:
                assert getattr(seen[name], field) == pytest.approx(value)


@pytest.mark.unit
@pytest.mark.parametrize('name', MESSAGE_TYPES)
def test_the_run_tag_is_read_from_the_raw_bytes_of_every_message(name):
    """The recorder keeps only its run's messages by reading the tag at a fixed offset, without deserialising."""
    from rclpy.serialization import serialize_message

    from shake_table_graph.topics import raw_run_tag
    raw = serialize_message(build(name))
    assert raw_run_tag(raw) == 0xDEADBEEF
    store = project_typestore()
    typename = f'{MSG_PACKAGE}/msg/{name}'
    assert raw_run_tag(bytes(store.serialize_cdr(store.deserialize_cdr(raw, typename), typename))) == 0xDEADBEEF
