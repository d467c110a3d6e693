from setuptools import find_packages, setup

package_name = 'humanoid_recording'
# The package's files of the repository's config/, their one source: config/ here holds links
# to them (copied by a plain install, linked by scripts/setup.sh's --symlink-install), found in
# share/ through the ament index (humanoid_description.parameters.config_path).
CONFIG = ['config/recording.yaml', 'config/evaluation.yaml']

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
    description='rosbag2-format MCAP recorder, player and reader.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
            'recorder_node = humanoid_recording.recorder_node:main',
            'player_node = humanoid_recording.player_node:main',
        ],
    },
)
