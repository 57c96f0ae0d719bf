"""launch/mapper.launch.py: installed, its arguments and node, and run where launch_ros exists."""

import filecmp
import importlib.util
import os
import pathlib
import sys
import time
import types

from ament_index_python.packages import get_package_share_directory
import pytest
from test_package import _console_scripts

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / 'launch' / 'mapper.launch.py'


def test_the_launch_file_is_installed():
    share = pathlib.Path(get_package_share_directory('occgrid_ism'))
    installed = share / 'launch' / 'mapper.launch.py'
    assert installed.is_file(), 'setup.py data_files must install launch/*.launch.py'
    assert filecmp.cmp(installed, LAUNCH_FILE, shallow=False)


class _Recorded:
    """A stand-in for a launch class: records its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs

    def __eq__(self, other):
        return type(self) is type(other) and (self.args, self.kwargs) == (other.args,
                                                                          other.kwargs)

    def __repr__(self):
        return f'{type(self).__name__}{self.args}{self.kwargs}'


def _stand_ins(monkeypatch):
    """Put recording stand-ins of the launch and launch_ros names the file imports in place."""
    classes = {}
    modules = {
        'launch': ['LaunchDescription'], 'launch.actions': ['DeclareLaunchArgument'],
        'launch.substitutions': ['LaunchConfiguration', 'PathJoinSubstitution'],
        'launch_ros': [], 'launch_ros.actions': ['Node'],
        'launch_ros.parameter_descriptions': ['ParameterValue'],
        'launch_ros.substitutions': ['FindPackageShare'],
    }
    for module_name, names in modules.items():
        module = types.ModuleType(module_name)
        for name in names:
            classes[name] = type(name, (_Recorded,), {})
            setattr(module, name, classes[name])
        monkeypatch.setitem(sys.modules, module_name, module)
    return types.SimpleNamespace(**classes)


def _load(path):
    spec = importlib.util.spec_from_file_location('mapper_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def test_the_launch_file_declares_namespace_sim_time_and_params_file(monkeypatch):
    """Run the file against stand-ins (launch_ros is not among the pip wheels)."""
    c = _stand_ins(monkeypatch)
    description = _load(LAUNCH_FILE)
    (actions,) = description.args
    declared = {a.args[0]: a.kwargs['default_value'] for a in actions
                if isinstance(a, c.DeclareLaunchArgument)}
    assert set(declared) == {'namespace', 'use_sim_time', 'params_file', 'log_level'}
    assert declared['namespace'] == '' and declared['use_sim_time'] == 'false'
    share = c.PathJoinSubstitution([c.FindPackageShare('occgrid_ism'), 'config', 'robot.yaml'])
    assert declared['params_file'] == share
    assert (pathlib.Path(get_package_share_directory('occgrid_ism')) / 'config'
            / 'robot.yaml').is_file()
    (node,) = [a for a in actions if isinstance(a, c.Node)]
    kw = node.kwargs
    assert kw['package'] == 'occgrid_ism' and kw['executable'] in _console_scripts()
    assert kw['executable'] == 'ism_mapper' and kw['name'] == 'ism_mapper'
    assert kw['namespace'] == c.LaunchConfiguration('namespace')
    assert kw['parameters'][0] == c.LaunchConfiguration('params_file')
    assert kw['parameters'][1] == {'use_sim_time': c.ParameterValue(
        c.LaunchConfiguration('use_sim_time'), value_type=bool)}
    assert kw['ros_arguments'] == ['--log-level', c.LaunchConfiguration('log_level')]
    # Every launch configuration the node uses is declared.
    used = {a.args[0] for a in _walk(kw) if isinstance(a, c.LaunchConfiguration)}
    assert used <= set(declared)


def _walk(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _walk(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _walk(v)
    elif isinstance(value, _Recorded):
        yield value
        yield from _walk(list(value.args) + list(value.kwargs.values()))


@pytest.mark.process
def test_the_launch_file_starts_the_mapper_in_its_namespace(tmp_path):
    """Where launch_ros is importable (a sourced Jazzy): ros2 launch's own service runs it."""
    launch = pytest.importorskip('launch')
    pytest.importorskip('launch_ros')
    import asyncio

    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from rclpy.parameter_client import AsyncParameterClient
    from ros_helpers import ros_context, spin_until
    import yaml
    namespace = f'launch_test_{os.getpid()}'
    params = tmp_path / 'mapper.yaml'
    params.write_text(yaml.safe_dump({'/**/ism_mapper': {'ros__parameters': {
        'sensors': {'names': ['a'], 'a': {'pose': [0.0, 0.0, 0.0]}}}}}))
    service = launch.LaunchService(argv=[], noninteractive=True)
    service.include_launch_description(launch.LaunchDescription([IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(LAUNCH_FILE)),
        launch_arguments={'namespace': namespace, 'use_sim_time': 'true',
                          'params_file': str(params)}.items())]))
    loop = asyncio.new_event_loop()
    task = loop.create_task(service.run_async())
    try:
        with ros_context() as (context, executor):
            import rclpy
            node = rclpy.create_node('launch_observer', context=context)
            executor.add_node(node)

            def running():
                loop.run_until_complete(asyncio.sleep(0.1))
                return ('ism_mapper', f'/{namespace}') in node.get_node_names_and_namespaces()

            end = time.monotonic() + 60
            while time.monotonic() < end and not running():
                executor.spin_once(timeout_sec=0.05)
            assert ('ism_mapper', f'/{namespace}') in node.get_node_names_and_namespaces()
            client = AsyncParameterClient(node, f'/{namespace}/ism_mapper')
            assert client.wait_for_services(timeout_sec=10.0)
            future = client.get_parameters(['use_sim_time'])
            assert spin_until(executor, future.done)
            assert future.result().values[0].bool_value is True
            node.destroy_node()
    finally:
        service.shutdown()
        loop.run_until_complete(task)
        loop.close()
