"""Shared fixtures of the SUMO-layer tests.

* Every test session builds its networks in a private cache (``$FTC_CACHE_DIR`` points to a
  pytest temporary folder), so no test depends on, or writes to, a user's cache.
* ``requires_sumo``: tests that need libsumo and the SUMO binaries are skipped cleanly where
  they are missing.
* The small networks (``single_section``, ``isolated_intersection``) are built once per
  session; SUMO runs stay short (120-600 simulated seconds).
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

from ftc_contracts.ros.domains import first_free
from sim_ros.network import NetworkBuildError, find_binary, load_network
from sim_ros.scenario import IncidentSpec, load_scenarios, realise
from sim_ros.sumo_seam import sumo_available


def _sumo_ready() -> bool:
    if not sumo_available():
        return False
    try:
        find_binary('netconvert')
    except NetworkBuildError:
        return False
    return True


SUMO_READY = _sumo_ready()

# DDS isolation for the ROS node tests: localhost only, and domains of this test session's
# own. Without ROS_DOMAIN_ID in the environment the session claims the first free block of
# three ids in 10-45 (ROS_DOMAIN_ID the first; the tests that need more take the next
# two), held until the session ends, so two sessions at once never share one
# (ftc_contracts.ros.domains); bring-up's own are 50-101 (ftc_ros.ros.bringup.DOMAIN_IDS).
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
TEST_DOMAIN_BLOCKS = range(10, 46, 3)
_SESSION_DOMAINS = None
if 'ROS_DOMAIN_ID' not in os.environ:
    _SESSION_DOMAINS = first_free(TEST_DOMAIN_BLOCKS, kind='tests')
    if _SESSION_DOMAINS is None:
        raise RuntimeError(f'every block of ROS domain ids {TEST_DOMAIN_BLOCKS.start}-'
                           f'{TEST_DOMAIN_BLOCKS.stop - 1} is held by another test session; '
                           'set ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(_SESSION_DOMAINS.domain)


def pytest_runtest_setup(item):
    if item.get_closest_marker('requires_sumo') and not SUMO_READY:
        pytest.skip('libsumo or the SUMO binaries (sumo, netconvert) are not installed')


@pytest.fixture(scope='session', autouse=True)
def ftc_cache_dir(tmp_path_factory) -> Path:
    """Point ``FTC_CACHE_DIR`` at a fresh folder for the whole session, then restore it."""
    folder = tmp_path_factory.mktemp('ftc_cache')
    old = os.environ.get('FTC_CACHE_DIR')
    os.environ['FTC_CACHE_DIR'] = str(folder)
    yield folder
    if old is None:
        os.environ.pop('FTC_CACHE_DIR', None)
    else:
        os.environ['FTC_CACHE_DIR'] = old


@pytest.fixture(scope='session')
def book():
    """The shipped scenarios.yaml."""
    return load_scenarios()


def _build(name: str):
    if not SUMO_READY:
        pytest.skip('SUMO is not installed')
    return load_network(name)


@pytest.fixture(scope='session')
def single_section_net(ftc_cache_dir):
    return _build('single_section')


@pytest.fixture(scope='session')
def isolated_net(ftc_cache_dir):
    return _build('isolated_intersection')


@pytest.fixture(scope='session')
def corridor_net(ftc_cache_dir):
    """The corridor network: built (about 0.3 s); simulated by one slow test only (10
    simulated minutes of the freeway entry)."""
    return _build('corridor')


@pytest.fixture
def make_plan(book):
    """A short copy of the ``smoke`` scenario, realised with a seed.

    ``make_plan(seed=1, network='single_section', duration_s=300, warmup_s=60,
    factor=1.0, incident=(start_s, end_s) or None)``"""
    def make(seed: int = 1, *, network: str = 'single_section', duration_s: float = 300,
             warmup_s: float = 60, factor: float = 1.0, incident=None):
        sc = dataclasses.replace(
            book.get('smoke'), network=network, duration_s=float(duration_s),
            warmup_s=float(warmup_s), demand_factors=(float(factor),),
            incident=IncidentSpec(*incident) if incident else None)
        return realise(sc, seed)
    return make


@pytest.fixture
def make_sim(book, make_plan, tmp_path):
    """A prepared (not started) Simulation of a short smoke copy; use it as ``with sim:``."""
    from sim_ros.runner import RunSetup, prepare_run

    def make(net, seed: int = 1, *, tripinfo_file: Path | None = None, **plan_kw):
        plan = make_plan(seed, network=net.spec.name, **plan_kw)
        run_dir = tmp_path / f'run-{net.spec.name}-{seed}'
        run_dir.mkdir()
        return prepare_run(RunSetup(plan, book, net=net, tripinfo_file=tripinfo_file), run_dir)
    return make
