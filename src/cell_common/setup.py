from setuptools import find_packages, setup

package_name = 'cell_common'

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
    description='What every node of the cell needs: node main, blocking calls, QoS, parameters, errors.',
    license='Apache-2.0',
)
