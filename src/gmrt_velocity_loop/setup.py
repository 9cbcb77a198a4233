from setuptools import find_packages, setup

package_name = 'gmrt_velocity_loop'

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
    description='Current loop (MCC card PI, SCR amplifier, armature circuit) and velocity loop (counter-torque card lead/lag); the drive node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'drive = gmrt_velocity_loop.drive_node:main',
        ],
    },
)
