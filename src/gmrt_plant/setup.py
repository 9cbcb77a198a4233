from setuptools import find_packages, setup

package_name = 'gmrt_plant'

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
    description='Plant of one GMRT antenna axis: four-inertia mechanics, brushed DC motor, friction, backlash, hardware limits, wind-gust torque; plant and wind nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = gmrt_plant.plant_node:main',
            'wind = gmrt_plant.wind_node:main',
        ],
    },
)
