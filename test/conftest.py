"""Test tiers and the one plan cache of a test run.

Tiers (markers registered in pytest.ini), assigned here by directory so a new test file is
classified by where it is put, never by editing it:

- ``unit``: test/unit and the files directly under test/ (lint): no ROS graph is started.
- ``graph``: test/graph: nodes started as processes, probed over DDS.
- ``e2e``: test/e2e: whole motions (scripts/run_motion.sh, scripts/dev/closed_loop.py).
- ``campaign``: test/campaign: statistical campaigns, hours of CPU; never part of a plain run
  (scripts/test.sh, CI). They are collected only when the marker expression names them
  (``-m campaign``).

Modules that tests share and the product does not ship (the sample traffic generator) live in
test/support, which is put on the path here.

Items run tier by tier (unit, graph, e2e, campaign), each tier in its collection order, so the
fast tier reports first and plans solved by the planner's unit tests are read back from the
cache by the graph and end-to-end runs.

The plan cache: every test that plans (the planner's unit tests, the closed-loop runs, the
planner node in the graph runs) uses one folder and the node's settings (config/planner.yaml,
read by ``node_planner_settings``), so a request is solved at most once per test run. The
folder is ``$HUMANOID_PLAN_CACHE`` if set and not empty, else the clone's build/plan_cache (the
one scripts/start.sh uses); ``HUMANOID_PLAN_CACHE=`` (empty) gives a fresh folder for the run
(under build/test_plan_caches, removed at its end), every plan solved once (a cold run, as CI
on a fresh clone). The folder is exported as
``HUMANOID_PLAN_CACHE`` for the processes the tests start.
"""
import os
import shutil
import sys
import tempfile

import pytest

TEST_ROOT = os.path.dirname(os.path.abspath(__file__))
# test/support: modules the tests share (a traffic generator), shipped in no package.
SUPPORT = os.path.join(TEST_ROOT, 'support')
sys.path.insert(0, SUPPORT)
ROOT = os.path.dirname(TEST_ROOT)
TIERS = ('unit', 'graph', 'e2e', 'campaign')
_cache_dir = None
_fresh = []          # a fresh folder made for this run (HUMANOID_PLAN_CACHE empty), removed after


def tier_of(path):
    """The tier of a test file, from the first folder of its path under test/."""
    relative = os.path.relpath(os.path.abspath(str(path)), TEST_ROOT)
    parts = relative.split(os.sep)
    if len(parts) > 1 and parts[0] in TIERS:
        return parts[0]
    return 'unit'


def _names_campaign(markexpr):
    return 'campaign' in (markexpr or '')


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    keep, dropped = [], []
    for item in items:
        tier = tier_of(item.path)
        if not any(mark.name == tier for mark in item.iter_markers()):
            item.add_marker(getattr(pytest.mark, tier))
        if tier == 'campaign' and not _names_campaign(config.getoption('markexpr')):
            dropped.append(item)
        else:
            keep.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
    order = {tier: index for index, tier in enumerate(TIERS)}
    keep.sort(key=lambda item: order[tier_of(item.path)])     # stable: collection order kept
    items[:] = keep


def plan_cache_folder(tmp_path_factory):
    """The run's plan cache folder (see the module docstring); exported for subprocesses."""
    global _cache_dir
    if _cache_dir is None:
        chosen = os.environ.get('HUMANOID_PLAN_CACHE')
        if chosen is None:
            chosen = os.path.join(ROOT, 'build', 'plan_cache')
        elif not chosen:
            # Not under pytest's basetemp: a concurrent pytest run of the same user may prune it.
            parent = os.path.join(ROOT, 'build', 'test_plan_caches')
            os.makedirs(parent, exist_ok=True)
            chosen = tempfile.mkdtemp(prefix='run_', dir=parent)
            _fresh.append(chosen)
        _cache_dir = os.path.abspath(os.path.expanduser(chosen))
        os.environ['HUMANOID_PLAN_CACHE'] = _cache_dir
    return _cache_dir


@pytest.fixture(scope='session', autouse=True)
def plan_cache_dir(tmp_path_factory):
    """The one plan cache folder of this test run (also $HUMANOID_PLAN_CACHE from here on)."""
    yield plan_cache_folder(tmp_path_factory)
    for folder in _fresh:
        shutil.rmtree(folder, ignore_errors=True)


def node_planner_settings():
    """PlannerSettings as the planner node makes them: config/planner.yaml's values (the one
    source of both), so a plan cached by a test is the node's plan and the other way round."""
    from humanoid_planner.planner import PlannerSettings
    return PlannerSettings()


@pytest.fixture(scope='session')
def shared_planner(plan_cache_dir):
    """One Planner for the run: the node's settings, the run's plan cache."""
    pytest.importorskip('casadi')
    pytest.importorskip('pinocchio')
    from humanoid_planner.plan_cache import PlanCache
    from humanoid_planner.planner import Planner
    return Planner(node_planner_settings(), plan_cache=PlanCache(plan_cache_dir))
