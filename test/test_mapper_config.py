"""The mapper's parameters from a parameter file, as map_from_bag reads them; no rclpy.init."""

import math
import os

from occgrid_ism.ros.mapper_config import build_mapper, declare_mapper
from occgrid_ism.ros.parameter_files import FileParameters, load_parameters
from occgrid_ism.ros.parameters import ParameterError
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _config(values):
    return declare_mapper(FileParameters(values))


def test_the_demo_parameter_file_gives_its_sensor_and_grid():
    values = load_parameters([os.path.join(ROOT, 'config', 'mapper.yaml')])
    declare = FileParameters(values)
    config = declare_mapper(declare)
    assert declare.unknown() == []
    spec, mapper = build_mapper(config)
    assert (spec.width, spec.height, spec.resolution) == (500, 500, 0.02)
    assert [s.name for s in config.sensors] == ['scanner']
    assert config.sensors[0].pose_kind == 'topic' and config.sensors[0].source == 'sensor_pose'
    assert mapper.sectors == 3 and mapper.prior == values['prior']


def test_defaults_fill_what_the_file_leaves_out_and_ints_pass_for_floats():
    config = _config({'resolution': 1, 'sensors': {'names': ['a'], 'a': {'fov': 0.3}}})
    assert config.resolution == 1.0 and isinstance(config.resolution, float)
    assert config.width == 500 and config.transform_tolerance == 0.3
    assert config.sensors[0].pose_kind == 'tf' and config.sensors[0].device.fov == 0.3


@pytest.mark.parametrize('values, needle', [
    ({'resolution': 'fine'}, "'resolution'"),
    ({'resolution': -1.0}, "'resolution'"),
    ({'width': 2.5}, "'width'"),
    ({'ism': 'fancy'}, "'ism'"),
    ({'sensors': {'names': []}}, 'sensors.names'),
    ({'sensors': {'names': ['a'], 'a': {'topic': 'bad topic!'}}}, 'sensors.a.topic'),
    ({'sensors': {'names': ['a'], 'a': {'pose': [0.0, math.nan, 0.0]}}}, 'sensors.a.pose'),
])
def test_bad_values_name_the_parameter(values, needle):
    values.setdefault('sensors', {'names': ['a']})
    with pytest.raises(ParameterError, match=needle):
        _config(values)


def test_unknown_parameters_are_reported():
    sensors = {'names': ['a'], 'a': {'presett': 'paper'}}
    declare = FileParameters({'resolutoin': 0.05, 'sensors': sensors})
    declare_mapper(declare)
    assert declare.unknown() == ['resolutoin', 'sensors.a.presett']


def test_kernels_are_numpy_by_default_and_a_bad_choice_is_named():
    assert _config({'sensors': {'names': ['a']}}).kernels == 'numpy'
    with pytest.raises(ParameterError, match="'kernels'"):
        _config({'kernels': 'cuda', 'sensors': {'names': ['a']}})
