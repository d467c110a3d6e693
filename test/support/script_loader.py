"""Import a script of scripts/ (or scripts/dev/) as a module, for tests of its functions."""
import importlib.util
import os
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))


def load_script(name):
    """Import scripts/NAME.py (or scripts/dev/NAME.py) as a module; its folder goes on sys.path
    first, for the scripts' bootstrap import of _env beside them."""
    folder = os.path.join(ROOT, 'scripts')
    if not os.path.exists(os.path.join(folder, f'{name}.py')):
        folder = os.path.join(folder, 'dev')
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(name, os.path.join(folder, f'{name}.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
