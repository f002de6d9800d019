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

import pytest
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
