from setuptools import find_packages, setup

package_name = 'cell_campaign'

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
    description='The campaign on the brought-up cell, its report and offline studies, and the cell command.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cell = cell_campaign.cli:main',
        ],
    },
)
