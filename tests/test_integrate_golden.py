"""The integrators against their own output at commit d94082e, before the issue 17
batch speed-up (fixtures/golden/integrate_d94082e.npz, made by make_integrate_golden.py
there with the old code; not values of the code under test, and not a physics
reference: the physics is checked against closed forms and DOP853 in test_dynamics.py
and test_elastic.py). A speed-up is correct when it changes no number beyond rounding.

- The real-time `Stepper` feeds the wire: bit for bit (its path is unchanged).
- The batch `integrate` by default takes the Stepper's route: bit for bit too.
- `integrate(method="structured")` takes another route through the same Magnus steps
  (the modes decoupled from the rigid rows once the thrust is gone, the modal block's
  constant exponential, a blocked chain of the step maps): the same steps, so the same
  numbers up to rounding. Tolerance GOLDEN_RTOL of each state's largest magnitude over the run:
  rounding of 1e4 steps (about 1e4 x 1e-16), and far below the method's own error,
  which bench_simulate.py measures against DOP853 at rtol 1e-9 as about 4e-9 on the
  states (1.6e-10 rad on the angles), i.e. about 1e-6 of the state scale.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sim.integrate import Stepper, integrate
from sim.model import Observation

GOLDEN_DIR = Path(__file__).parents[1] / "fixtures" / "golden"
GOLDEN_RTOL = 1e-11


def _maker():
    spec = importlib.util.spec_from_file_location(
        "make_integrate_golden", GOLDEN_DIR / "make_integrate_golden.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


MAKER = _maker()
CASES = MAKER.CASES


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN_DIR / "integrate_d94082e.npz") as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("name", sorted(CASES))
def test_batch_integrate_is_bit_for_bit_the_old_code(name, golden):
    scenario, overrides, duration, _ = CASES[name]
    model = MAKER.model_of(scenario, overrides, duration)
    run = integrate(model, duration, MAKER.RATE_HZ)
    assert run.states.tobytes() == golden[f"{name}/states"].tobytes()


@pytest.mark.parametrize("name", sorted(CASES))
def test_structured_integrate_matches_the_old_code(name, golden):
    scenario, overrides, duration, _ = CASES[name]
    model = MAKER.model_of(scenario, overrides, duration)
    run = integrate(model, duration, MAKER.RATE_HZ, method="structured")
    want = golden[f"{name}/states"]
    assert run.states.shape == want.shape
    scale = np.max(np.abs(want), axis=0)
    err = np.max(np.abs(run.states - want), axis=0)
    assert np.all(err <= GOLDEN_RTOL * scale), (err / np.where(scale > 0, scale, 1.0)).max()
    # The observation is the model's of these states (the instruments read it).
    assert np.array_equal(run.observation.t_s, np.arange(want.shape[0]) * (1.0 / MAKER.RATE_HZ))


def test_an_unknown_method_is_refused():
    model = MAKER.model_of("rigid-normal", {}, 0.1)
    with pytest.raises(ValueError, match="method"):
        integrate(model, 0.1, MAKER.RATE_HZ, method="fast")


@pytest.mark.parametrize("name", sorted(n for n, c in CASES.items() if c[3]))
def test_stepper_is_bit_for_bit_the_old_code(name, golden):
    scenario, overrides, duration, samples = CASES[name]
    model = MAKER.model_of(scenario, overrides, duration)
    st = Stepper(model, 1.0 / MAKER.RATE_HZ)
    zs, obs = [], []
    for _ in range(samples):
        obs.append(st.advance())
        zs.append(st._z.copy())
    assert np.array_equal(np.array(zs), golden[f"{name}/stepper"])
    if f"{name}/stepper_obs/t_s" in golden:
        for field in Observation.names():
            got = np.array([getattr(o, field) for o in obs])
            # Bit for bit, signed zeros included (they would show on the wire).
            assert got.tobytes() == golden[f"{name}/stepper_obs/{field}"].tobytes(), field


@pytest.mark.parametrize("scenario", ["case5", "rigid-normal"])
def test_batch_path_equals_the_stepper_with_substeps_and_odd_chunks(scenario):
    """At 200 Hz (5 Magnus steps per sample) and chunks that split samples' steps unevenly
    (7 steps), the batch path gives the Stepper's states to rounding, by either route
    (the chunks group the chained products otherwise); with its default chunks the
    exact route gives them bit for bit."""
    model = MAKER.model_of(scenario, {}, 1.5)
    st = Stepper(model, 1.0 / 200.0)
    ref = np.array([st.state] + [(st.advance(), st.state)[1] for _ in range(300)])
    assert integrate(model, 1.5, 200.0).states.tobytes() == ref.tobytes()
    scale = np.max(np.abs(ref), axis=0)
    for method in ("exact", "structured"):
        run = integrate(model, 1.5, 200.0, chunk_steps=7, method=method)
        assert np.all(np.abs(run.states - ref).max(axis=0) <= GOLDEN_RTOL * scale), method


def test_blocked_chains_equal_the_plain_recurrence():
    """chain_blocked and chain_constant against the step-by-step loop they replace."""
    from sim.structured import chain_blocked, chain_constant

    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 37, 1000):
        maps = np.eye(4) + 0.05 * rng.standard_normal((n, 4, 4))
        z = [rng.standard_normal(4)]
        for E in maps:
            z.append(E @ z[-1])
        assert np.allclose(chain_blocked(maps, z[0]), np.array(z), rtol=1e-13, atol=1e-13)
        E = np.eye(3) + 0.05 * rng.standard_normal((3, 3))
        w = rng.standard_normal((n, 3))
        q = [rng.standard_normal(3)]
        for wk in w:
            q.append(E @ q[-1] + wk)
        assert np.allclose(chain_constant(E, w, q[0]), np.array(q), rtol=1e-13, atol=1e-12)


def test_phi_functions_match_their_closed_forms():
    """phi_1(K) = K^-1 (e^K - I), phi_2(K) = K^-2 (e^K - I - K) (invertible K) and
    e^K against scipy.linalg.expm, for a damped oscillator's exponent as in the modes."""
    import scipy.linalg

    from sim.structured import phi_functions

    w, zeta, h = 620.0, 0.02, 1e-3
    K = h * np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    E, phi = phi_functions(K, 3)
    eye = np.eye(2)
    assert np.allclose(E, scipy.linalg.expm(K), rtol=1e-14, atol=1e-14)
    Ki = np.linalg.inv(K)
    assert np.allclose(phi[0], Ki @ (E - eye), rtol=1e-12, atol=1e-14)
    assert np.allclose(phi[1], Ki @ Ki @ (E - eye - K), rtol=1e-10, atol=1e-14)
