from glob import glob

from setuptools import find_packages, setup

package_name = 'cell_view'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/layouts', glob('layouts/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Countersinking cell maintainers',
    maintainer_email='cell@example.org',
    description='The running cell in Foxglove: the live_view node, its 3D scene and a layout.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'live_view = cell_view.live_view_node:main',
        ],
    },
)
