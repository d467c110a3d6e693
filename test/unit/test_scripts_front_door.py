"""The scripts' front door: every script answers --help from a fresh shell, exit 0, and
writes nothing into the checkout (no set-up, no run folder, no byte code)."""
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
SCRIPTS = os.path.join(ROOT, 'scripts')
SOURCED = {'env.sh', 'topic_list.sh', 'graph_session.sh', '_env.py'}    # libraries, not commands


def commands(folder):
    return sorted(name for name in os.listdir(folder)
                  if name.endswith(('.sh', '.py')) and name not in SOURCED
                  and os.path.isfile(os.path.join(folder, name)))


USER = commands(SCRIPTS)
DEV = commands(os.path.join(SCRIPTS, 'dev'))


def fresh_shell_environment():
    """The environment of a new terminal: none of scripts/env.sh's variables, the venv's bin
    off PATH (python3 is the system one), byte-code writing left on. HUMANOID_VENV stays: a
    worktree may share another checkout's venv."""
    env = dict(os.environ)
    venv = env.get('HUMANOID_VENV') or env.get('VIRTUAL_ENV') or ''
    for name in ('HUMANOID_ENV_READY', 'HUMANOID_ROOT', 'HUMANOID_ROS_PREFIX', 'PYTHONPATH',
                 'VIRTUAL_ENV', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'LD_LIBRARY_PATH',
                 'PYTHONDONTWRITEBYTECODE', 'HUMANOID_ENV_REEXEC',
                 # The ROS wheels' own bootstrap (ros_wheels_bootstrapper.pth) sets
                 # LD_LIBRARY_PATH once and marks it done here: without its paths the mark
                 # would make rclpy fail to load its libraries.
                 '_ROS_WHEELS_BOOTSTRAP_COMPLETE'):
        env.pop(name, None)
    if venv:
        env['HUMANOID_VENV'] = venv
        bin_dir = os.path.join(venv, 'bin')
        env['PATH'] = os.pathsep.join(p for p in env.get('PATH', '').split(os.pathsep)
                                      if os.path.realpath(p) != os.path.realpath(bin_dir))
    return env


def checkout_files():
    """(path, size, mtime) of every file of the checkout but .git's, the test run's plan
    cache and the planner's kernel cache (which the run's other tests, on other pytest-xdist
    workers, write at any time), and the virtual environment's: only that it is there (its
    60 k files took 4 s per walk; a set-up run shows in build/, install/ and log/)."""
    found = set()
    written = {os.path.realpath(os.environ.get(name) or os.devnull)
               for name in ('HUMANOID_PLAN_CACHE', 'HUMANOID_KERNEL_CACHE')}
    venvs = {os.path.realpath(path) for path in (os.path.join(ROOT, '.venv'),
                                                 os.environ.get('HUMANOID_VENV') or os.devnull)}
    for top, dirs, files in os.walk(ROOT):
        found.update((os.path.relpath(os.path.join(top, d), ROOT), 0, 0) for d in dirs
                     if os.path.realpath(os.path.join(top, d)) in venvs)
        dirs[:] = [d for d in dirs if not (top == ROOT and d == '.git')
                   and os.path.realpath(os.path.join(top, d)) not in written | venvs]
        for name in files + [d for d in dirs]:
            path = os.path.join(top, name)
            try:
                stat = os.lstat(path)
            except FileNotFoundError:
                continue
            found.add((os.path.relpath(path, ROOT), stat.st_size if name in files else 0,
                       stat.st_mtime_ns if name in files else 0))
    return found


def test_the_user_and_developer_commands_are_where_the_documentation_says():
    assert {'run_motion.sh', 'test.sh', 'setup.sh', 'start.sh', 'evaluate.py',
            'results_table.py'} <= set(USER)
    assert not [name for name in USER if name.startswith('bench_')]
    assert {'closed_loop.py', 'bench_planner.py', 'flight_table.py'} <= set(DEV)


@pytest.mark.parametrize('script', USER + [f'dev/{name}' for name in DEV])
def test_help_exits_0_and_writes_nothing(script):
    before = checkout_files()
    done = subprocess.run([os.path.join(SCRIPTS, script), '--help'], capture_output=True,
                          text=True, env=fresh_shell_environment(), cwd=ROOT, timeout=120)
    after = checkout_files()
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'usage' in (done.stdout + done.stderr).lower(), done.stdout
    assert after == before, sorted(after ^ before)[:10]


def test_run_motion_refuses_an_unknown_option_before_setting_anything_up():
    done = subprocess.run([os.path.join(SCRIPTS, 'run_motion.sh'), '--no-such-option'],
                          capture_output=True, text=True, env=fresh_shell_environment(),
                          timeout=60)
    assert done.returncode == 2
    assert 'see --help' in done.stderr and 'setup' not in done.stdout


@pytest.mark.parametrize('args', [['run_motion.sh', 'backflip', '--out'],
                                  ['robustness.sh', '--trials'], ['start.sh', '--domain-id']])
def test_an_option_without_its_value_is_named(args):
    done = subprocess.run([os.path.join(SCRIPTS, args[0]), *args[1:]], capture_output=True,
                          text=True, env=fresh_shell_environment(), timeout=60)
    assert done.returncode == 2
    assert f'{args[-1]} needs a value' in done.stderr, done.stderr
