"""Setup script of the formation_planner_ros ament_python package."""

from glob import glob
import os
from xml.etree import ElementTree

from setuptools import find_packages, setup

PACKAGE_NAME = 'formation_planner_ros'
HERE = os.path.dirname(os.path.abspath(__file__))


def manifest_version() -> str:
    """Return the version of package.xml: the one place the version is written."""
    return ElementTree.parse(os.path.join(HERE, 'package.xml')).getroot().findtext('version')


setup(
    name=PACKAGE_NAME,
    version=manifest_version(),
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages',
         ['resource/' + PACKAGE_NAME]),
        ('share/' + PACKAGE_NAME, ['package.xml']),
        ('share/' + PACKAGE_NAME + '/config',
         glob('config/*.yaml') + glob('config/*.rviz') + glob('config/*.xml')),
        ('share/' + PACKAGE_NAME + '/config/scenarios',
         glob('config/scenarios/*.yaml')),
        ('share/' + PACKAGE_NAME + '/launch', glob('launch/*.py')),
    ],
    # matplotlib: the CLI's --plot and the benchmarks' figures; tqdm: bench progress.
    install_requires=['setuptools', 'numpy', 'scipy', 'piqp', 'PyYAML', 'matplotlib', 'tqdm'],
    zip_safe=True,
    maintainer='formation_planner_ros maintainers',
    maintainer_email='maintainers@formation-planner.invalid',
    description='Real-time convex-optimisation replanner for drone formations '
                'facing pop-up threats, with ROS 2 nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'formation-planner = formation_planner_ros.tools.cli:main',
            'replanner = formation_planner_ros.ros.replanner:main',
            'mock_formation = formation_planner_ros.ros.mock_formation:main',
            'threat_publisher = formation_planner_ros.ros.threat_publisher:main',
            'path_echo = formation_planner_ros.ros.path_echo:main',
        ],
    },
)
