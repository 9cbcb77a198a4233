from setuptools import find_packages, setup

package_name = 'gmrt_sysid'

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
    description='System identification from measured data (DAQ import, FRF, ERA, N4SID, grey-box) and model reduction.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
