"""Run the importing script inside the project's environment (scripts/env.sh).

Every Python script under scripts/ imports this module first::

    import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)

From a shell that has not sourced scripts/env.sh (a fresh terminal, cron, an IDE) the
project's packages, the colcon-built messages and the ROS 2 wheels' prefixes are not on the
path, and the first import of rclpy or humanoid_* fails with ModuleNotFoundError. So, unless
env.sh of this very checkout is already in effect under the venv's interpreter, the script is
executed again, unchanged (same argv, same working directory), by the venv's python3 with
env.sh sourced. env.sh fails loudly when there is no venv yet (run scripts/setup.sh).

scripts/dev/_env.py is a symbolic link to this file; the checkout is found from its real path.
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
_MARK = 'HUMANOID_ENV_READY'        # set by scripts/env.sh once it has fully run
_AGAIN = 'HUMANOID_ENV_REEXEC'      # set here: a second re-exec would be a loop


def _in_env():
    if os.environ.get(_MARK) != ROOT:
        return False
    venv = os.environ.get('HUMANOID_VENV', '')
    return bool(venv) and os.path.realpath(sys.prefix) == os.path.realpath(venv)


def _reexec():
    script = os.path.abspath(sys.argv[0])
    if os.environ.get(_AGAIN) == '1':
        sys.exit(f'{os.path.basename(script)}: scripts/env.sh did not set up the environment '
                 f'(HUMANOID_VENV={os.environ.get("HUMANOID_VENV", "")!r}); run '
                 f'{ROOT}/scripts/setup.sh')
    os.environ[_AGAIN] = '1'
    shell = ('root="$1"; shift; . "$root/scripts/env.sh" || exit 1; '
             'exec "$HUMANOID_VENV/bin/python3" "$@"')
    try:
        os.execv('/bin/bash', ['bash', '-c', shell, 'humanoid-env', ROOT, script,
                               *sys.argv[1:]])
    except OSError as error:
        sys.exit(f'{os.path.basename(script)}: cannot start bash for scripts/env.sh: {error}')


def _run_as_script():
    """True when the running program is a script of scripts/ (not, say, a test importing one)."""
    main = getattr(sys.modules.get('__main__'), '__file__', None)
    if not main:
        return False
    folder = os.path.dirname(os.path.realpath(main))
    return folder in (os.path.join(ROOT, 'scripts'), os.path.join(ROOT, 'scripts', 'dev'))


if _run_as_script() and not _in_env():
    _reexec()
os.environ.pop(_AGAIN, None)
