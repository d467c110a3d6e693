"""Lint is a test: ruff over the project's Python sources."""
import os
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))


def test_ruff_is_clean():
    ruff = os.path.join(os.path.dirname(sys.executable), 'ruff')
    # --no-cache: nothing written into the checkout (the scripts' front-door tests, on another
    # pytest-xdist worker, check that the checkout does not change under them).
    result = subprocess.run([ruff, 'check', '--no-cache', 'src', 'scripts', 'test'], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
