from __future__ import annotations

# ruff: noqa: E402  (the BLAS setting below must come before anything imports numpy)
import os
import sys

assert "numpy" not in sys.modules, "tests/conftest.py must pin the BLAS threads before numpy loads"

# One BLAS thread before numpy loads, as the `burnout` command sets it
# (burnout.cli.pin_blas_threads): OpenBLAS rounds the models' small products differently
# with another thread count, and the golden tests compare bit for bit. Child processes
# the tests start inherit it.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import dataclasses
import subprocess

import pytest
from helpers.background import PAPER_TEST, start_paper_check
from helpers.replay_files import rerun_env

from sim.profiles import Profile
from sim.scenario import Scenario
from sim.vehicle import Vehicle, load_vehicle


@pytest.fixture(scope="session")
def nitehawk() -> Vehicle:
    return load_vehicle("nitehawk9")


def constant_vehicle(
    base: Vehicle, *, stiffness: float, damping: float, roll_rate: float, thrust: float = 0.0
) -> Vehicle:
    """`base` with constant coefficients (SI): the setting of the analytic solutions."""
    return dataclasses.replace(
        base,
        restoring_n_m_rad=Profile.constant(stiffness),
        aero_damping_n_m_s_rad=Profile.constant(damping),
        jet_damping_n_m_s_rad=Profile.constant(0.0),
        thrust_n=Profile.constant(thrust),
        roll_rate_rad_s=Profile.constant(roll_rate),
    )


def quiet(**fields: object) -> Scenario:
    """A rigid scenario with no perturbation and the given fields (the setting of the
    analytic solutions of the rigid equations (3)-(4))."""
    return dataclasses.replace(Scenario(rigid=True), **fields)  # type: ignore[arg-type]


@pytest.fixture()
def env(tmp_path, monkeypatch):
    """An environment for the Rerun tools with analytics off and a private config
    folder, applied to this process too (the tests that write or verify .rrd files)."""
    e = rerun_env(tmp_path)
    monkeypatch.setenv("XDG_CONFIG_HOME", e["XDG_CONFIG_HOME"])
    monkeypatch.setenv("CI", "1")
    return e


# The paper comparison's freshness check runs beside the suite (tests/helpers/background.py)
# when the session selected its test; its test waits for it and reads the verdict.
PAPER_CHECK_KEY = pytest.StashKey[subprocess.Popen]()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The paper check's test goes last: its process then has the whole suite's time to
    finish beside the other tests (tests/test_docs.py comes early in the alphabet)."""
    items.sort(key=lambda item: item.nodeid.endswith(PAPER_TEST))  # stable: others keep order


def pytest_collection_finish(session: pytest.Session) -> None:
    if session.config.option.collectonly:
        return
    if any(item.nodeid.endswith(PAPER_TEST) for item in session.items):
        session.config.stash[PAPER_CHECK_KEY] = start_paper_check()


def pytest_sessionfinish(session: pytest.Session) -> None:
    proc = session.config.stash.get(PAPER_CHECK_KEY, None)
    if proc is not None and proc.poll() is None:  # the session ended first (-x, Ctrl-C)
        proc.kill()
        proc.communicate()


@pytest.fixture()
def paper_check(request: pytest.FixtureRequest) -> subprocess.Popen:
    """The background `docs/paper_comparison.py --check` of this session (started here
    when the test was not collected as such, e.g. run by a pattern the hook missed)."""
    stash = request.config.stash
    if PAPER_CHECK_KEY not in stash:
        stash[PAPER_CHECK_KEY] = start_paper_check()
    return stash[PAPER_CHECK_KEY]
