from glob import glob

from setuptools import find_packages, setup

package_name = 'cell_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Countersinking cell maintainers',
    maintainer_email='cell@example.org',
    description=(
        'The simulated countersinking cell: sim clock, master and slave robots, '
        'spindle feed drive, DAQ and telecentric camera.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_clock = cell_sim.sim_clock_node:main',
            'master_robot = cell_sim.master_robot_node:main',
            'slave_robot = cell_sim.slave_robot_node:main',
            'spindle_drive = cell_sim.spindle_drive_node:main',
            'daq = cell_sim.daq_node:main',
            'camera = cell_sim.camera_node:main',
        ],
    },
)
