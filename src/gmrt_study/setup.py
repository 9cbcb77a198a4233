from setuptools import find_packages, setup

package_name = 'gmrt_study'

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
    maintainer='gmrt-servo developers',
    maintainer_email='servo@gmrt-servo.dev',
    description='Studies on the simulated axis: pointing in wind for the three controllers over a fleet of antennas (gmrt study wind).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
