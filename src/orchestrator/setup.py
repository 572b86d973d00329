from glob import glob

from setuptools import find_packages, setup

package_name = 'orchestrator'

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
        'The two-step active-learning procedure per hole, feature extraction '
        'and the campaign record.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'feature_extractor = orchestrator.feature_extractor_node:main',
            'orchestrator = orchestrator.orchestrator_node:main',
        ],
    },
)
