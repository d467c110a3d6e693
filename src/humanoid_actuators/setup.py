from glob import glob

from setuptools import Extension, find_packages, setup

package_name = 'humanoid_actuators'

# The compiled per-physics-step plugin (plugin.py falls back to numpy if it is missing, hence
# optional). -ffp-contract=off: no fused multiply-add, so it stays bitwise equal to numpy.
# scripts/setup.sh builds it in place, next to its source, because the project imports src/.
plugin_fast = Extension(
    package_name + '._plugin_fast',
    sources=[package_name + '/_plugin_fast.c'],
    extra_compile_args=['-ffp-contract=off'],
    optional=True,
)

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    ext_modules=[plugin_fast],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml'] + glob('urdf/*') + glob('meshes/*')),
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
