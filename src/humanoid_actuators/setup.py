from glob import glob

from setuptools import find_packages, setup

package_name = 'humanoid_actuators'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml'] + glob('urdf/*') + glob('meshes/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    description='Motor, gear and battery model of the MIT Humanoid, eq. (1)-(5): a plain library.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
        ],
    },
)
