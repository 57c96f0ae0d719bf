"""The layer contract of the package, read from its import graph (nested imports too)."""

import ast
import os

import pytest

ROOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'occgrid_ism')

#: Layers from the bottom up: a module imports only from lower layers or from its own package.
LAYERS = (
    ('kernels',),
    ('model', 'geometry'),
    ('ism', 'grid'),
    ('mapping',),
    ('em_fusion',),
    ('sim', 'datasets', 'evaluation', 'calibration'),
    ('ros',),
    ('nodes', 'tools'),
)

#: The ROS-free core: every layer below ``ros``.
CORE = {p for layer in LAYERS[:LAYERS.index(('ros',))] for p in layer}

#: Top-level modules the core must never import: ROS client libraries and message packages.
ROS_MODULES = ('rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'rosbags', 'tf2_ros',
               'message_filters', 'launch', 'launch_ros')


def _is_ros(module):
    top = module.split('.')[0]
    return top in ROS_MODULES or top.endswith(('_msgs', '_srvs', '_interfaces'))


def import_graph(root=ROOT):
    """Return ``{module: {imported module, ...}}`` of every module under ``root``."""
    graph = {}
    for folder, _, files in os.walk(root):
        for name in files:
            if not name.endswith('.py'):
                continue
            path = os.path.join(folder, name)
            parts = os.path.relpath(path, os.path.dirname(root))[:-3].split(os.sep)
            if parts[-1] == '__init__':
                parts.pop()
            module = '.'.join(parts)
            with open(path) as f:
                tree = ast.parse(f.read(), path)
            imported = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    imported.update(a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    imported.add(node.module)
                    if node.module.split('.')[0] == 'occgrid_ism':
                        # ``from occgrid_ism.grid import dense`` imports a module.
                        imported.update(f'{node.module}.{a.name}' for a in node.names)
            graph[module] = imported
    return graph


def _package(module):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else None


def _internal(graph, module, target):
    """``target`` as a module of the graph (a name imported from a module is that module)."""
    while target and target not in graph:
        target = target.rpartition('.')[0]
    return target if target and target != module and target != 'occgrid_ism' else None


def violations(graph):
    """Return the broken rules of ``graph``: one line each, naming the import."""
    rank = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    found = []
    internal = {}
    for module, imported in sorted(graph.items()):
        package = _package(module)
        internal[module] = set()
        for target in sorted(imported):
            if package in CORE and _is_ros(target):
                found.append(f'{module} imports {target}: the core never imports ROS')
            if target.split('.')[0] != 'occgrid_ism':
                continue
            other = _internal(graph, module, target)
            if other is None:
                continue
            internal[module].add(other)
            dest = _package(other)
            if package is None or dest is None or dest == package:
                continue
            if package not in rank or dest not in rank:
                found.append(f'{module} imports {other}: a package outside the layers')
            elif rank[dest] >= rank[package]:
                found.append(f'{module} imports {other}: {package} may import only layers '
                             f'below it, not {dest}')
    found.extend(f'import cycle: {" -> ".join(cycle)}' for cycle in _cycles(internal))
    return found


def _cycles(edges):
    """Return one cycle (a list of modules, first repeated last) per strongly connected part."""
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                cycles.append(sorted(part) + [sorted(part)[0]])

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return cycles


def test_the_package_keeps_its_layers():
    graph = import_graph()
    assert 'occgrid_ism.mapping' in graph and 'occgrid_ism.nodes.ism_mapper' in graph
    assert violations(graph) == []


def test_every_subpackage_has_a_layer():
    packages = {_package(m) for m in import_graph()} - {None}
    assert packages == {p for layer in LAYERS for p in layer}


@pytest.mark.parametrize('module, target, expected', [
    ('occgrid_ism.grid.cells', 'rclpy', 'the core never imports ROS'),
    ('occgrid_ism.model.readings', 'sensor_msgs.msg', 'the core never imports ROS'),
    ('occgrid_ism.grid.dense', 'occgrid_ism.ros.qos', 'grid may import only layers below'),
    ('occgrid_ism.kernels', 'occgrid_ism.ism.disc', 'kernels may import only layers below'),
    ('occgrid_ism.ros.range_fusion', 'occgrid_ism.nodes.ism_mapper', 'ros may import only'),
    ('occgrid_ism.tools.map_from_bag', 'occgrid_ism.nodes.ism_mapper.IsmMapper',
     'tools may import only layers below it, not nodes'),
    ('occgrid_ism.ism.footprint', 'occgrid_ism.ism.disc', 'import cycle'),
])
def test_a_broken_import_is_reported(module, target, expected):
    graph = import_graph()
    assert violations(graph) == []
    graph[module] = graph[module] | {target}
    found = violations(graph)
    assert any(expected in line for line in found), found
