"""The structured route's compiled kernel (sim/structured_kernel.py) and what it is built
from: the model's affine form, the phi-functions, the balancing of the series' degrees.

References, none of them the code under test: the model's dense assembly
(`AttitudeModel.augmented_matrices`, what the exact route and the Stepper use), the
exact route's observation (bit for bit d94082e's, tests/test_integrate_golden.py), the
numpy structured path (the same Magnus steps without the kernel), the phi-functions'
closed forms, and the balanced norm of a matrix whose balancing is known. The states
themselves are held to the golden in tests/test_integrate_golden.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from sim.elastic import ModalCoupling
from sim.integrate import integrate
from sim.model import build_model
from sim.scenario import load_scenario, packaged_scenario_names
from sim.structured import integrate_samples, phi_functions, structured_solution
from sim.vehicle import load_vehicle

# Rounding of one entry's few operations (a product and a sum of two or three terms).
AFFINE_RTOL = 1e-15
# Rounding over 10 000 steps, as tests/test_integrate_golden.py's GOLDEN_RTOL.
ROUTE_RTOL = 1e-11

CASES = [(name, {}) for name in packaged_scenario_names()] + [
    ("normal", {"aeroelastic": "full", "n_modes": 3}),
    ("case5", {"aeroelastic": "full"}),
]


def _model(name, overrides, duration_s=10.0):
    sc = load_scenario(name).with_overrides({"duration_s": duration_s, **overrides})
    return build_model(load_vehicle(sc.vehicle), sc)


@pytest.mark.parametrize(("name", "overrides"), CASES, ids=lambda c: str(c))
def test_affine_form_is_the_dense_assembly(name, overrides):
    """constant + sum_k f_k(t) B_k equals the model's dense matrices entry by entry, to
    the rounding of an entry's few operations, through the burn and after it."""
    model = _model(name, overrides)
    t = np.linspace(0.0, 12.0, 2401)
    c = model.coefficients(t)
    dense = model.augmented_matrices(t)
    affine = model.affine_matrices(c)
    assert affine is not None
    scale = np.max(np.abs(dense), axis=0)
    err = np.max(np.abs(affine.dense() - dense), axis=0)
    assert np.all(err <= AFFINE_RTOL * scale), (name, (err / np.where(scale > 0, scale, 1)).max())
    # Nothing where the dense matrices are zero at every time (no spurious terms).
    assert not np.any(affine.dense()[:, scale == 0])


@pytest.mark.parametrize("name", ["normal", "case5", "lock-in", "rigid-bent"])
def test_structured_observation_is_the_exact_routes(name):
    """The structured route's observation (accelerations from the affine form, the
    coefficients computed once) equals the exact route's (dense matrices) to rounding."""
    model = _model(name, {}, 3.0)
    a = integrate(model, 3.0, 1000.0, method="structured").observation.columns()
    b = integrate(model, 3.0, 1000.0).observation.columns()
    for field, want in b.items():
        scale = max(float(np.max(np.abs(want))), 1e-300)
        assert np.max(np.abs(a[field] - want)) <= ROUTE_RTOL * scale, field


@dataclass(frozen=True)
class _DenseOnlyCoupling:
    """A coupling without the affine form (only the ElasticCoupling protocol)."""

    inner: ModalCoupling

    @property
    def n_modes(self) -> int:
        return self.inner.n_modes

    @property
    def initial(self) -> str:
        return self.inner.initial

    @property
    def initial_scale(self) -> float:
        return self.inner.initial_scale

    def contribute(self, c, A, b, layout) -> None:
        self.inner.contribute(c, A, b, layout)

    def station_motion(self, x, xdot, layout):
        return self.inner.station_motion(x, xdot, layout)


def test_a_coupling_without_the_affine_form_takes_the_numpy_path():
    """No `affine_parts`: the structured route falls back to the numpy path (the same
    steps), and the kernel's states equal that path's to rounding."""
    sc = load_scenario("case5").with_overrides({"duration_s": 2.0})
    vehicle = load_vehicle(sc.vehicle)
    model = build_model(vehicle, sc)
    assert isinstance(model.elastic, ModalCoupling)
    dense_only = build_model(vehicle, sc, _DenseOnlyCoupling(model.elastic))
    assert dense_only.affine_matrices(dense_only.coefficients(np.zeros(1))) is None
    t = np.arange(2001) * 1e-3
    fallback, _ = structured_solution(dense_only, t, 1, 1e-3)
    numpy_path = integrate_samples(model, 2000, 1, 1e-3)
    assert np.array_equal(fallback, numpy_path)
    kernel, _ = structured_solution(model, t, 1, 1e-3)
    scale = np.max(np.abs(numpy_path), axis=0)
    assert np.all(np.abs(kernel - numpy_path).max(axis=0) <= ROUTE_RTOL * scale)


@pytest.mark.parametrize("h_s", [1e-3, 5e-3])
def test_phi_functions_by_either_route_match_their_closed_forms(h_s):
    """Two modes (block diagonal K): phi_1 = K^-1 (e^K - I), phi_2 = K^-2 (e^K - I - K)
    and e^K against scipy.linalg.expm; h = 1 ms takes the Taylor series (balanced norm
    about 0.6), 5 ms the block exponentials (norm about 3)."""
    import scipy.linalg

    K = np.zeros((4, 4))
    for i, (w, zeta) in enumerate(((200.0, 0.02), (620.0, 0.01))):
        K[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = h_s * np.array(
            [[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    E, phi = phi_functions(K, 4)
    eye = np.eye(4)
    assert np.allclose(E, scipy.linalg.expm(K), rtol=1e-13, atol=1e-14)
    Ki = np.linalg.inv(K)
    assert np.allclose(phi[0], Ki @ (E - eye), rtol=1e-11, atol=1e-14)
    assert np.allclose(phi[1], Ki @ Ki @ (E - eye - K), rtol=1e-9, atol=1e-14)
    assert not phi[:, :2, 2:].any() and not phi[:, 2:, :2].any()  # the modes stay apart


def test_balanced_norm_recovers_a_known_balancing():
    """|D^-1 S D| for a symmetric S and power-of-two D: balancing undoes D, so the norm
    comes back to about S's (Parlett-Reinsch stops within its 0.95 factor), far below
    the unbalanced one; and it never exceeds the unbalanced norm."""
    from sim.magnus import BALANCE_LIMIT
    from sim.structured_kernel import balanced_norm

    rng = np.random.default_rng(3)
    S = np.abs(rng.standard_normal((5, 5)))
    S = S + S.T
    D = 2.0 ** np.array([0, 12, -7, 20, 3])
    M = S * (D[None, :] / D[:, None])
    unbalanced = np.max(np.sum(M, axis=0))
    got = balanced_norm(M, BALANCE_LIMIT)
    assert got <= 1.5 * np.max(np.sum(S, axis=0))
    assert got < 1e-3 * unbalanced
