from setuptools import find_packages, setup

package_name = 'humanoid_mpc'
# The package's files of the repository's config/, their one source: config/ here holds links
# to them (copied by a plain install, linked by scripts/setup.sh's --symlink-install), found in
# share/ through the ament index (humanoid_description.parameters.config_path).
CONFIG = ['config/mpc.yaml']

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', CONFIG),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    description='Landing MPC on the lumped-mass model, OSQP.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
            'mpc_node = humanoid_mpc.mpc_node:main',
        ],
    },
)
