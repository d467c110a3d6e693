from glob import glob

from setuptools import find_packages, setup

package_name = 'humanoid_description'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml'] + glob('urdf/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    description='The one robot description (URDF) and loaders for MuJoCo and Pinocchio.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
        ],
    },
)
