from setuptools import Extension, find_packages, setup

package_name = 'humanoid_actuators'
# The package's files of the repository's config/, their one source: config/ here holds links
# to them (copied by a plain install, linked by scripts/setup.sh's --symlink-install), found in
# share/ through the ament index (humanoid_description.parameters.config_path).
CONFIG = ['config/actuators.yaml']

# The compiled per-physics-step plugin; optional, since plugin.py falls back to numpy without it.
# -ffp-contract=off: no fused multiply-add, so it stays bitwise equal to numpy. scripts/setup.sh
# also builds it in place, next to its source, because the project imports src/ (PYTHONPATH).
try:
    import numpy
except ImportError:  # numpy's headers are needed; without them only the numpy path exists
    ext_modules = []
else:
    ext_modules = [Extension(
        package_name + '._plugin_fast',
        sources=[package_name + '/_plugin_fast.c'],
        include_dirs=[numpy.get_include()],
        extra_compile_args=['-ffp-contract=off'],
        optional=True,
    )]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    ext_modules=ext_modules,
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', CONFIG),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    description='Motor, gear and battery model of the MIT Humanoid, eq. (1)-(5): a plain library.',
    license='BSD-3-Clause',
    entry_points={
        'console_scripts': [
        ],
    },
)
