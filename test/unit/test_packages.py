"""The packages against their package.xml and against each other, from their imports.

- Every package a package's code imports is one of its package.xml dependencies (a ROS package
  by its name, a Python module by its rosdep key, a module with no rosdep key named in the
  package.xml's pip-only comment and pinned in requirements.txt).
- Which package may import which: the judge (humanoid_recording) imports nothing of the graph
  it judges, the WBIC and the executive import nothing of each other.
- Each package installs the config/ files it reads, and every config/ file has one package.
"""
import ast
import os
import re
import sys
import xml.etree.ElementTree as ElementTree

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
SRC = os.path.join(ROOT, 'src')
PYTHON_PACKAGES = sorted(name for name in os.listdir(SRC)
                         if os.path.isfile(os.path.join(SRC, name, 'setup.py')))

# Python modules that are not ROS packages: their rosdep keys (rosdistro's python.yaml).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'scipy': 'python3-scipy',
               'matplotlib': 'python3-matplotlib', 'imageio': 'python3-imageio',
               'mujoco': 'python3-mujoco-pip', 'pinocchio': 'pinocchio',
               'casadi': 'casadi-pip', 'mcap_ros2': 'mcap-ros2-support'}
# Modules without a rosdep key: their PyPI names (requirements.txt).
PIP_ONLY = {'osqp': 'osqp', 'adam': 'adam-robotics', 'mcap': 'mcap',
            'imageio_ffmpeg': 'imageio-ffmpeg'}

# package -> packages of this project it must never import.
NEVER = {
    'humanoid_recording': ('humanoid_wbic', 'humanoid_mpc', 'humanoid_executive',
                           'humanoid_planner', 'humanoid_sim'),
    'humanoid_wbic': ('humanoid_executive', 'humanoid_recording'),
    'humanoid_executive': ('humanoid_wbic', 'humanoid_mpc', 'humanoid_recording'),
    'humanoid_mpc': ('humanoid_executive', 'humanoid_wbic', 'humanoid_recording'),
    'humanoid_description': tuple(p for p in PYTHON_PACKAGES if p != 'humanoid_description'),
}


def imported_modules(package):
    """{top-level module: [file:line, ...]} of the package's own Python modules."""
    found = {}
    base = os.path.join(SRC, package, package)
    for directory, _, files in os.walk(base):
        for name in files:
            if not name.endswith('.py'):
                continue
            path = os.path.join(directory, name)
            with open(path, encoding='utf-8') as stream:
                tree = ast.parse(stream.read(), path)
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    modules = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    modules = [node.module]
                else:
                    continue
                for module in modules:
                    top = module.split('.')[0]
                    if top != package and top not in sys.stdlib_module_names:
                        found.setdefault(top, []).append(
                            f'{os.path.relpath(path, ROOT)}:{node.lineno}')
    return found


def manifest(package):
    with open(os.path.join(SRC, package, 'package.xml'), encoding='utf-8') as stream:
        text = stream.read()
    root = ElementTree.fromstring(text)
    depends = {element.text.strip() for tag in ('depend', 'exec_depend')
               for element in root.iter(tag)}
    match = re.search(r'<!-- pip only[^:]*: ([^>]*?) -->', text)
    pip = {name.strip() for name in match.group(1).split(',')} if match else set()
    return depends, pip


def pinned_requirements():
    with open(os.path.join(ROOT, 'requirements.txt'), encoding='utf-8') as stream:
        return {re.split(r'[=<>\[; ]', line.strip())[0].lower() for line in stream
                if line.strip() and not line.startswith('#')}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_declares_every_import(package):
    depends, pip = manifest(package)
    pinned = pinned_requirements()
    missing = []
    for module, where in sorted(imported_modules(package).items()):
        if module in PIP_ONLY:
            name = PIP_ONLY[module]
            if name not in pip or name not in pinned:
                missing.append(f'{name} (pip only: in the comment and requirements.txt) '
                               f'for {where[0]}')
        elif ROSDEP_KEYS.get(module, module) not in depends:
            missing.append(f'{ROSDEP_KEYS.get(module, module)} for {where[0]}')
    assert not missing, f'src/{package}/package.xml lacks ' + ', '.join(missing)
    for name in pip:
        assert name in pinned, f'{package}: pip-only {name} is not in requirements.txt'


@pytest.mark.parametrize('package', sorted(NEVER))
def test_package_imports_nothing_it_must_not(package):
    imports = imported_modules(package)
    wrong = {other: imports[other] for other in NEVER[package] if other in imports}
    assert not wrong, f'{package} imports {wrong}'


def test_each_config_file_is_installed_by_one_package():
    owners = {}
    for package in PYTHON_PACKAGES:
        folder = os.path.join(SRC, package, 'config')
        if not os.path.isdir(folder):
            continue
        with open(os.path.join(SRC, package, 'setup.py'), encoding='utf-8') as stream:
            setup_py = stream.read()
        for name in sorted(os.listdir(folder)):
            link = os.path.join(folder, name)
            # A link to the repository's config/, the one source; never a copy.
            assert os.path.islink(link), f'{link} must be a link into config/'
            assert os.path.realpath(link) == os.path.join(ROOT, 'config', name), link
            assert f"'config/{name}'" in setup_py, f'{package}/setup.py does not install {name}'
            owners.setdefault(name, []).append(package)
    config = sorted(n for n in os.listdir(os.path.join(ROOT, 'config')) if n.endswith('.yaml'))
    assert sorted(owners) == config, f'config files without a package: ' \
                                     f'{sorted(set(config) - set(owners))}'
    assert all(len(packages) == 1 for packages in owners.values()), owners
