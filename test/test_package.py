"""The package contract: package.xml is a ROS package, and `ros2 run` finds every executable."""

import ast
import os
import pathlib

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from catkin_pkg.package import parse_package

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _console_scripts():
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return [ast.literal_eval(e).split('=')[0].strip() for e in value.elts]
    raise AssertionError('setup.py declares no console_scripts')


def test_package_xml_is_a_ros_package():
    package = parse_package(str(ROOT / 'package.xml'))
    package.validate()
    assert package.name == 'occgrid_ism'
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    exec_names = {d.name for d in package.exec_depends}
    for name in ('rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_srvs',
                 'python3-numpy', 'python3-scipy'):
        assert name in exec_names, name
    assert '@' in package.maintainers[0].email


def test_ros2_run_finds_every_console_script():
    prefix = pathlib.Path(get_package_prefix('occgrid_ism'))
    scripts = _console_scripts()
    assert 'ism_mapper' in scripts and 'scan_simulator' in scripts
    for name in scripts:
        path = prefix / 'lib' / 'occgrid_ism' / name
        assert path.is_file(), path
        assert os.access(path, os.X_OK), path


def test_config_is_installed():
    share = pathlib.Path(get_package_share_directory('occgrid_ism'))
    assert (share / 'package.xml').is_file()
    for path in (ROOT / 'config').rglob('*.yaml'):
        assert (share / path.relative_to(ROOT)).is_file(), path
