from setuptools import find_packages, setup

package_name = 'gmrt_lqg'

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
    description='Optimal controllers for the eq 3.16 design model: LQR, LQ tracker, Kalman estimator, LQG, LQ tracking with integral action; the LQG node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'lqg = gmrt_lqg.lqg_node:main',
        ],
        # found by name through gmrt_common.controllers (the ground floor imports no controller)
        'gmrt_servo.controllers': [
            'lqg = gmrt_lqg.controller:LqgController',
        ],
    },
)
