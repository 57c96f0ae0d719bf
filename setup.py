"""Build script of the occgrid_ism ament_python package."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'occgrid_ism'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/scenes', glob('config/scenes/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='occgrid_ism maintainers',
    maintainer_email='maintainers@occgrid-ism.dev',
    description='Occupancy grids from nearest-target range sensors (exact and sectoral ISM).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'ism_mapper = occgrid_ism.nodes.ism_mapper:main',
            'scan_simulator = occgrid_ism.nodes.scan_simulator:main',
            'robot_simulator = occgrid_ism.nodes.robot_simulator:main',
            'evaluate_map = occgrid_ism.tools.evaluate_map:main',
            'bringup_monitor = occgrid_ism.nodes.bringup_monitor:main',
            'map_from_bag = occgrid_ism.tools.map_from_bag:main',
            'record_bag = occgrid_ism.tools.record_bag:main',
            'calibrate_sensor = occgrid_ism.tools.calibrate_sensor:main',
        ],
    },
)
