from setuptools import find_packages, setup

package_name = 'cell_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Countersinking cell maintainers',
    maintainer_email='cell@example.org',
    description='rosbag2-compatible MCAP bags: library, recorder and player nodes, the cell bag verbs.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_record = cell_bag.cli:bag_record_main',
            'bag_play = cell_bag.cli:bag_play_main',
        ],
    },
)
