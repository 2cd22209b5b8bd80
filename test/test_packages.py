"""Each package.xml declares what its package imports, and the layering of docs/architecture.md holds."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

SRC = Path(__file__).resolve().parents[1] / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))
PYTHON_PACKAGES = [p for p in PACKAGES if (SRC / p / 'setup.py').is_file()]
#: rosdep keys of the third-party modules (pip-only ones by rosdep's ``-pip`` convention).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'rosbags': 'python3-rosbags-pip', 'mcap': 'python3-mcap-pip',
               'openseespy': 'python3-openseespy-pip', 'foxglove': 'python3-foxglove-sdk-pip',
               'websocket': 'python3-websocket', 'distributed': 'python3-distributed-pip',
               'optuna': 'python3-optuna-pip',
               # distributed's own serializer, a dependency it always brings (engine.check_workers)
               'cloudpickle': 'python3-distributed-pip'}
#: The ROS packages the code imports as Python modules under their own name.
ROS_MODULES = {'rclpy', 'rcl_interfaces', 'diagnostic_msgs', 'std_msgs', 'builtin_interfaces',
               'ament_index_python'}
#: What a package may import from this workspace (docs/architecture.md "Packages").
ALLOWED = {
    'shake_table_graph': {'shake_table_msgs'},
    'discrete_time': set(),
    'ground_motion': {'discrete_time', 'shake_table_graph'},
    'numerical_structure': {'shake_table_msgs', 'shake_table_graph', 'shake_table_paper', 'discrete_time'},
    'nsbc_controller': {'shake_table_msgs', 'shake_table_graph', 'shake_table_paper', 'discrete_time', 'ground_motion'},
    'table_plant': {'shake_table_msgs', 'shake_table_graph', 'shake_table_paper', 'numerical_structure',
                    'discrete_time'},
    'metrics': {'shake_table_msgs', 'shake_table_graph', 'ground_motion'},
    'shake_table_paper': set(),
    'shake_table_experiment': {'shake_table_paper', 'shake_table_graph', 'discrete_time', 'ground_motion',
                               'numerical_structure',
                               'nsbc_controller', 'table_plant', 'metrics'},
    'shake_table_launch': {'shake_table_msgs', 'shake_table_paper', 'shake_table_graph', 'numerical_structure',
                           'nsbc_controller', 'table_plant', 'metrics', 'shake_table_experiment'},
    'shake_table_studies': {'shake_table_paper', 'numerical_structure', 'nsbc_controller', 'table_plant', 'metrics',
                            'shake_table_experiment', 'shake_table_launch'},
    'shake_table_bringup': set(PACKAGES) - {'shake_table_bringup'},
}
#: The packages that are launch and configuration, the only ones beside the nodes and the plumbing that may start
#: or join a ROS graph.
GRAPH_PACKAGES = {'shake_table_graph', 'shake_table_launch', 'shake_table_bringup'}
#: Modules that hold nodes (the only ones that may import rclpy, the plumbing's rclpy parts or messages).
NODE_MODULES = {'node.py', 'recorder_node.py', 'scorer_node.py', 'live_node.py'}


def _imports(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (also inside functions)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def _modules(package: str) -> list[Path]:
    return sorted((SRC / package / package).rglob('*.py'))


def _declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / 'package.xml').getroot()
    return {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag)}


def _required(package: str) -> set[str]:
    keys = set()
    for path in _modules(package):
        for name in _imports(path) - {package}:
            if name in PACKAGES or name in ROS_MODULES:
                keys.add(name)
            elif name in ROSDEP_KEYS:
                keys.add(ROSDEP_KEYS[name])
            else:
                assert name in sys.stdlib_module_names, f'{path}: imports {name!r}, which no rule maps to a rosdep key'
    return keys


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_declares_exactly_what_the_package_imports(package):
    declared, required = _declared(package), _required(package)
    assert required - declared == set(), f'{package}/package.xml misses {sorted(required - declared)}'
    assert declared - required == set(), f'{package}/package.xml declares unused {sorted(declared - required)}'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_a_package_imports_only_the_packages_below_it(package):
    ours = {name for path in _modules(package) for name in _imports(path)} & set(PACKAGES)
    assert ours - {package} <= ALLOWED[package], f'{package} imports {sorted(ours - {package} - ALLOWED[package])}'


@pytest.mark.parametrize('package', [p for p in PYTHON_PACKAGES if p not in GRAPH_PACKAGES])
def test_no_core_module_imports_rclpy_or_the_graph_runtime(package):
    """Cores are plain numpy/scipy (ros2_control's split): only the node modules touch ROS."""
    for path in _modules(package):
        if path.name in NODE_MODULES:
            continue
        bad = _imports(path) & ({'rclpy', 'rcl_interfaces', 'diagnostic_msgs', 'shake_table_msgs'})
        assert not bad, f'{path.relative_to(SRC)} imports {sorted(bad)}'


def test_every_pip_only_rosdep_key_is_defined_in_docs_rosdep_yaml():
    """A full ROS 2 install resolves the ``-pip`` keys through docs/rosdep.yaml (rosdistro may not define them)."""
    import yaml
    defined = yaml.safe_load((SRC.parent / 'docs' / 'rosdep.yaml').read_text())
    used = {key for package in PYTHON_PACKAGES for key in _declared(package) if key.endswith('-pip')}
    assert used and used <= set(defined), f'docs/rosdep.yaml misses {sorted(used - set(defined))}'
    for key in used:
        assert defined[key]['ubuntu']['pip']['packages'], key


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix('').parts[1:]
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _module_imports(path: Path) -> set[str]:
    """The workspace modules ``path`` imports (also inside functions), by their dotted names."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f'{node.module}.{alias.name}' for alias in node.names)   # from package import module
    return names


def test_no_module_imports_itself_through_others():
    """No import circle between the workspace's modules, counting the imports inside functions (a circle there
    is one as much as at the top: it only fails later)."""
    modules = {_module_name(path): path for package in PYTHON_PACKAGES for path in _modules(package)}
    graph = {name: sorted(n for n in _module_imports(path) if n in modules and n != name)
             for name, path in modules.items()}
    state: dict[str, int] = {}           # 1: on the path being walked, 2: done
    stack: list[str] = []

    def walk(name: str) -> None:
        state[name] = 1
        stack.append(name)
        for nxt in graph[name]:
            if state.get(nxt) == 1:
                circle = stack[stack.index(nxt):] + [nxt]
                raise AssertionError('import circle: ' + ' -> '.join(circle))
            if nxt not in state:
                walk(nxt)
        stack.pop()
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            walk(name)


def _c_includes(package: str) -> set[str]:
    """The workspace packages whose headers the package's C sources include ("package/name.h")."""
    found = set()
    for path in list((SRC / package / package).glob('*.c')) + list((SRC / package / package).glob('*.h')):
        for line in path.read_text().splitlines():
            if line.startswith('#include "'):
                found.add(line.split('"')[1].split('/')[0])
    return found - {package}


def _build_needs(package: str) -> set[str]:
    """The workspace packages a package's build reads: the headers its C sources include, and theirs in turn, and
    ``discrete_time`` when its setup.py builds a kernel with ``discrete_time.kernel_build``."""
    needs, todo = set(), [package]
    while todo:
        for name in _c_includes(todo.pop()) - needs:
            needs.add(name)
            todo.append(name)
    if 'discrete_time.kernel_build' in (SRC / package / 'setup.py').read_text():
        needs.add('discrete_time')
    return needs - {package}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_builds_after_the_packages_whose_headers_it_includes(package):
    """A kernel that includes another package's header is built after it (colcon's order: build_depend)."""
    root = ET.parse(SRC / package / 'package.xml').getroot()
    build = {e.text.strip() for tag in ('depend', 'build_depend') for e in root.iter(tag)} & set(PACKAGES)
    needs = _build_needs(package)
    assert needs <= set(PACKAGES)
    assert build == needs, f'{package}/package.xml: build_depend {sorted(build)}, its build reads {sorted(needs)}'
