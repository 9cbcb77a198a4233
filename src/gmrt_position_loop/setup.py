from setuptools import find_packages, setup

package_name = 'gmrt_position_loop'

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
    description='Servo-computer position loop (G2, bilinear at T = 0.1 s, DAC, encoder) and the command source (step, ramp, sidereal track, test signals).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'position_loop = gmrt_position_loop.controller_node:main',
            'command_source = gmrt_position_loop.command_node:main',
        ],
        # found by name through gmrt_common.controllers (the ground floor imports no controller)
        'gmrt_servo.controllers': [
            'position_loop = gmrt_position_loop.position_loop:PositionLoop',
        ],
    },
)
