"""Package set-up for crossstrip_ros (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'crossstrip_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/urdf', glob('urdf/*.xacro')),
        ('share/' + PACKAGE + '/data', glob('data/*.csv')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='crossstrip_ros maintainers',
    maintainer_email='maintainers@crossstrip-ros.org',
    description='ROS 2 driver and kinematics for the crossed-elastic-strip continuum robot',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'calibrate = crossstrip_ros.clients.calibrate:main',
            'can_decode = crossstrip_ros.clients.can_decode:main',
            'driver = crossstrip_ros.nodes.driver_node:main',
            'kinematics = crossstrip_ros.nodes.kinematics_node:main',
            'live_view = crossstrip_ros.clients.live_view:main',
            'model_report = crossstrip_ros.measured.cli:report_main',
            'paper_experiment = crossstrip_ros.demo.paper_experiment:main',
            'plot_workspace = crossstrip_ros.measured.cli:workspace_main',
            'record = crossstrip_ros.clients.record:main',
            'send_goal = crossstrip_ros.clients.send_goal:main',
            'session_report = crossstrip_ros.clients.session_report:main',
            'slide_sim = crossstrip_ros.slide_sim.main:main',
            'teleop = crossstrip_ros.clients.teleop:main',
            'testbed = crossstrip_ros.demo.testbed:main',
            'trajectory = crossstrip_ros.nodes.trajectory_node:main',
        ],
    },
)
