"""Free-free bending modes of a slender vehicle: a finite-element Euler-Bernoulli beam.

Model
-----
* Hermite cubic beam elements, two degrees of freedom per node: deflection ``w`` (m) and
  slope ``theta = dw/dx`` (rad). Elements join consecutive input stations.
* Mass per length and EI vary *linearly* within each element between the two end-station
  values, and the element matrices integrate that variation exactly (4-point Gauss-Legendre:
  exact for the degree-7 mass integrand and the degree-3 stiffness integrand). Consistent
  (not lumped) element mass matrices. No rotary inertia, no shear deformation.
* Point masses: a mass at a position between nodes is distributed by the element's Hermite
  shape functions (``m N N^T``, the consistent point-mass matrix); at a node this reduces to
  adding ``m`` to that node's deflection DOF.
* Joints: the node at the joint position (a station, or a node inserted there if the joint is
  between stations, with properties interpolated linearly) is split into two nodes that share
  the deflection DOF but have independent slope DOFs, joined by a rotational spring
  ``k (theta_aft - theta_fwd)^2 / 2``. ``k = inf`` means a rigid joint (the node is not split,
  i.e. the continuous beam exactly); ``k = 0`` is a frictionless hinge.
* Rigid-body modes are removed analytically, not by an eigenvalue threshold: translation
  (``w = 1``, all slopes 0) and rotation (``w = x``, every slope DOF 1, including both sides of
  every joint) are exact null vectors of the stiffness matrix. The eigenproblem is solved with
  ``scipy.linalg.eigh`` in the mass-orthogonal complement of those two vectors, so every
  returned mode is mass-orthogonal to both rigid motions, and exactly two modes are dropped
  whatever the joint stiffness. A soft or zero-stiffness joint adds a genuine low (or zero)
  frequency mechanism mode (the two parts folding against each other about the joint); it is
  an elastic mode of the system and is returned like any other (a zero-stiffness hinge gives
  0 Hz, to rounding).
* Internally the problem is made dimensionless (x by L, mass by max(m), EI by max(EI)) so the
  solution does not depend on the scale of the inputs.

Conventions
-----------
* ``x`` from the nose (x = 0) to the tail (x = L).
* Each mode is mass-normalised, ``phi^T M phi = 1`` with the full FE mass matrix (distributed
  and point masses), so shapes are in kg^-1/2 (deflection per unit modal coordinate in
  kg^1/2 m) and slopes in kg^-1/2 m^-1.
* Sign: the tail deflection (x = L) of every returned shape is positive (if it is zero to
  rounding, the largest deflection is made positive).
* ``Modes.slopes`` at a joint station is the slope on the forward (nose) side of the joint;
  ``Modes.slopes_aft`` gives the aft side (both are equal away from joints).

Mass properties of the same distribution are in :mod:`sim.mass_properties`; the structural
table file (imperial units) is read by :mod:`sim.structure`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

__all__ = ["BeamModel", "Modes", "assemble_beam", "beam_modes"]

# 4-point Gauss-Legendre rule on [0, 1].
_GX, _GW = np.polynomial.legendre.leggauss(4)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW

_NODE_TOL = 1e-9  # relative to L: a joint this close to a station uses that station


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BeamModel:
    """The assembled finite-element model, in SI units.

    ``stiffness`` (N/m, N/rad, N m/rad blocks) and ``mass`` (kg, kg m, kg m^2 blocks) act on
    the DOF vector; node ``i`` at ``node_x_m[i]`` has deflection DOF ``w_dof[i]`` (m) and slope
    DOFs ``slope_dof_fwd[i]`` / ``slope_dof_aft[i]`` (rad; equal except at a split joint
    node). ``station_nodes[j]`` is the node of input station ``j``. ``rigid_modes`` holds the
    two rigid-body DOF vectors as columns: translation (w = 1 m) and rotation about the nose
    (w = x, slopes 1 rad).
    """

    stiffness: np.ndarray
    mass: np.ndarray
    node_x_m: np.ndarray
    w_dof: np.ndarray
    slope_dof_fwd: np.ndarray
    slope_dof_aft: np.ndarray
    station_nodes: np.ndarray
    rigid_modes: np.ndarray
    length_m: float

    @property
    def n_dof(self) -> int:
        return int(self.mass.shape[0])

    def interpolate(self, dof_vector: np.ndarray, x_m: float | np.ndarray) -> tuple[Any, Any]:
        """Deflection and slope of a DOF vector at positions ``x_m`` (m) by Hermite interpolation.

        Exact within each element of the FE model. At a joint the forward-side slope is
        returned. Returns ``(w, dw/dx)`` in the units of the DOF vector (and per m).
        """
        x = np.asarray(x_m, dtype=float)
        scalar = x.ndim == 0
        x = np.atleast_1d(x)
        if (
            np.any(~np.isfinite(x))
            or np.any(x < -_NODE_TOL * self.length_m)
            or np.any(x > self.length_m * (1 + _NODE_TOL))
        ):
            raise ValueError(f"x_m: expected positions inside [0, {self.length_m}] m")
        d = np.asarray(dof_vector, dtype=float)
        e = np.clip(np.searchsorted(self.node_x_m, x, side="right") - 1, 0, len(self.node_x_m) - 2)
        x0 = self.node_x_m[e]
        h = self.node_x_m[e + 1] - x0
        xi = np.clip((x - x0) / h, 0.0, 1.0)
        n, dn = _hermite(xi, h)
        dofs = np.stack(
            [self.w_dof[e], self.slope_dof_aft[e], self.w_dof[e + 1], self.slope_dof_fwd[e + 1]]
        )
        vals = d[dofs]  # (4, npts)
        w = np.sum(n * vals, axis=0)
        s = np.sum(dn * vals, axis=0)
        if scalar:
            return float(w[0]), float(s[0])
        return w, s


@dataclass(frozen=True, eq=False)
class Modes:
    """Elastic free-free modes (rigid-body modes removed), ascending frequency.

    Attributes:
        x_m: station positions from the nose, m, shape (n_stations,).
        frequencies_hz: natural frequencies, Hz, ascending, shape (n_modes,).
        shapes: mass-normalised deflections at the stations, kg^-1/2, (n_modes, n_stations);
            tail deflection positive.
        slopes: d(shape)/dx at the stations, kg^-1/2 m^-1; forward (nose) side at a joint.
        slopes_aft: as ``slopes`` but the aft side at a joint.
        dof_shapes: the full mass-normalised FE DOF vectors, (n_modes, n_dof).
        model: the FE model the modes belong to.
    """

    x_m: np.ndarray
    frequencies_hz: np.ndarray
    shapes: np.ndarray
    slopes: np.ndarray
    slopes_aft: np.ndarray
    dof_shapes: np.ndarray
    model: BeamModel = field(repr=False)

    @property
    def omega_rad_s(self) -> np.ndarray:
        """Circular frequencies, rad/s."""
        return 2.0 * math.pi * self.frequencies_hz

    def at(self, mode: int, x_m: float | np.ndarray) -> tuple[Any, Any]:
        """Deflection (kg^-1/2) and slope (kg^-1/2 m^-1) of mode ``mode`` at ``x_m`` (m)."""
        return self.model.interpolate(self.dof_shapes[mode], x_m)


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _positive_scalar(value: Any, name: str, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}: expected a finite positive number in {unit}, got {value!r}"
        ) from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: expected a finite positive number in {unit}, got {value!r}")
    return v


def _positive_array(values: Any, name: str, unit: str) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a 1-D sequence of positive numbers in {unit}") from None
    if a.ndim != 1 or a.size < 2:
        raise ValueError(
            f"{name}: expected a 1-D sequence of at least 2 values in {unit}, got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError(f"{name}: expected finite positive values in {unit}")
    return a


def _pairs(items: Any, name: str) -> list[tuple[float, float]]:
    if items is None:
        return []
    if isinstance(items, (str, bytes)) or not isinstance(items, Iterable):
        raise ValueError(f"{name}: expected a sequence of (position_m, value) pairs")
    out = []
    for i, item in enumerate(items):
        try:
            p, v = item
            p, v = float(p), float(v)
        except (TypeError, ValueError):
            raise ValueError(
                f"{name}[{i}]: expected a (position_m, value) pair of numbers"
            ) from None
        if math.isnan(p) or math.isnan(v):
            raise ValueError(f"{name}[{i}]: expected numbers, got NaN")
        out.append((p, v))
    return out


# --------------------------------------------------------------------------------------------
# Finite elements
# --------------------------------------------------------------------------------------------


def _hermite(xi: np.ndarray, h: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Hermite cubic shape functions and their x-derivatives at local coordinates ``xi``.

    DOF order [w_a, theta_a, w_b, theta_b]; returns arrays of shape (4, *xi.shape).
    """
    xi = np.asarray(xi, dtype=float)
    n = np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            h * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            h * (-(xi**2) + xi**3),
        ]
    )
    dn = np.stack(
        [
            (-6 * xi + 6 * xi**2) / h,
            1 - 4 * xi + 3 * xi**2,
            (6 * xi - 6 * xi**2) / h,
            -2 * xi + 3 * xi**2,
        ]
    )
    return n, dn


def _element_matrices(
    h: np.ndarray, m0: np.ndarray, m1: np.ndarray, e0: np.ndarray, e1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Element strain operators (n_el, 4 Gauss points, 4) with ``ke = gb^T gb``, and consistent
    mass matrices (n_el, 4, 4); m and EI linear in the element, quadrature exact."""
    xi = _GX[None, :]  # (1, G)
    hh = h[:, None]  # (E, 1)
    n = np.stack(
        [
            np.broadcast_to(1 - 3 * xi**2 + 2 * xi**3, (h.size, xi.size)),
            hh * (xi - 2 * xi**2 + xi**3),
            np.broadcast_to(3 * xi**2 - 2 * xi**3, (h.size, xi.size)),
            hh * (-(xi**2) + xi**3),
        ],
        axis=1,
    )  # (E, 4, G)
    b = np.stack(
        [
            (-6 + 12 * xi) / hh**2,
            (-4 + 6 * xi) / hh,
            (6 - 12 * xi) / hh**2,
            (-2 + 6 * xi) / hh,
        ],
        axis=1,
    )  # (E, 4, G)
    mg = m0[:, None] * (1 - xi) + m1[:, None] * xi  # (E, G)
    eg = e0[:, None] * (1 - xi) + e1[:, None] * xi
    wm = _GW[None, :] * mg * hh
    we = _GW[None, :] * eg * hh
    me = np.einsum("eg,eig,ejg->eij", wm, n, n)
    # Strain operator: curvature at each Gauss point, weighted so that ke = gb^T gb.
    gb = np.sqrt(we)[:, :, None] * np.transpose(b, (0, 2, 1))  # (E, G, 4)
    return gb, me


@dataclass(frozen=True)
class _Checked:
    L: float
    m: np.ndarray
    ei: np.ndarray
    lumped: list[tuple[float, float]]
    joints: list[tuple[float, float]]


def _check_inputs(
    length_m: Any, mass_per_length_kg_m: Any, ei_n_m2: Any, lumped: Any, joints: Any
) -> _Checked:
    L = _positive_scalar(length_m, "length_m", "m")
    m = _positive_array(mass_per_length_kg_m, "mass_per_length_kg_m", "kg/m")
    ei = _positive_array(ei_n_m2, "ei_n_m2", "N m^2")
    if m.size != ei.size:
        raise ValueError(
            f"ei_n_m2: expected the same number of stations as mass_per_length_kg_m "
            f"({m.size}), got {ei.size}"
        )
    tol = _NODE_TOL * L
    lump = _pairs(lumped, "lumped")
    for i, (p, mass) in enumerate(lump):
        if not (-tol <= p <= L + tol):
            raise ValueError(f"lumped[{i}]: expected position inside [0, {L}] m, got {p}")
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(f"lumped[{i}]: expected a finite positive mass in kg, got {mass}")
    lump = [(min(max(p, 0.0), L), mass) for p, mass in lump]
    jts = _pairs(joints, "joints")
    for i, (p, k) in enumerate(jts):
        if not (tol < p < L - tol):
            raise ValueError(f"joints[{i}]: expected position strictly inside (0, {L}) m, got {p}")
        if not k >= 0.0:
            raise ValueError(f"joints[{i}]: expected stiffness >= 0 N m/rad (inf = rigid), got {k}")
    positions = sorted(p for p, _ in jts)
    for a, b in itertools.pairwise(positions):
        if b - a <= tol:
            raise ValueError(f"joints: expected distinct positions, got two at {a} m")
    return _Checked(L, m, ei, lump, jts)


def _assemble_dimensionless(
    c: _Checked,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray], float, float]:
    """Assemble K^, M^ in x^ = x/L, m^ = m/m_ref, EI^ = EI/EI_ref; DOFs (w/L, theta)."""
    L = c.L
    m_ref = float(np.max(c.m))
    ei_ref = float(np.max(c.ei))
    n_st = c.m.size
    xs = np.linspace(0.0, 1.0, n_st)
    mh = c.m / m_ref
    eh = c.ei / ei_ref

    # Nodes: the stations, plus one inserted wherever a (non-rigid) joint falls between them.
    active = [(p / L, k) for p, k in c.joints if not math.isinf(k)]
    x_nodes = list(xs)
    m_nodes = list(mh)
    e_nodes = list(eh)
    joint_nodes: list[tuple[float, float]] = []  # (x^, k) located after insertion
    for xj, k in active:
        near = int(np.argmin(np.abs(xs - xj)))
        if abs(xs[near] - xj) <= _NODE_TOL:
            joint_nodes.append((xs[near], k))
        else:
            x_nodes.append(xj)
            m_nodes.append(float(np.interp(xj, xs, mh)))
            e_nodes.append(float(np.interp(xj, xs, eh)))
            joint_nodes.append((xj, k))
    order = np.argsort(x_nodes, kind="stable")
    xn = np.asarray(x_nodes)[order]
    mn = np.asarray(m_nodes)[order]
    en = np.asarray(e_nodes)[order]
    inv = np.empty_like(order)
    inv[order] = np.arange(order.size)
    station_nodes = inv[:n_st]

    n_nodes = xn.size
    is_joint = np.zeros(n_nodes, dtype=bool)
    k_joint = np.zeros(n_nodes)
    for xj, k in joint_nodes:
        i = int(np.argmin(np.abs(xn - xj)))
        is_joint[i] = True
        k_joint[i] = k * L / ei_ref  # dimensionless spring

    # DOF numbering, node by node: w, theta_fwd, [theta_aft if joint].
    w_dof = np.empty(n_nodes, dtype=int)
    s_fwd = np.empty(n_nodes, dtype=int)
    s_aft = np.empty(n_nodes, dtype=int)
    nd = 0
    for i in range(n_nodes):
        w_dof[i] = nd
        s_fwd[i] = nd + 1
        s_aft[i] = nd + 2 if is_joint[i] else nd + 1
        nd += 3 if is_joint[i] else 2

    h = np.diff(xn)
    gb, me = _element_matrices(h, mn[:-1], mn[1:], en[:-1], en[1:])
    edofs = np.stack([w_dof[:-1], s_aft[:-1], w_dof[1:], s_fwd[1:]], axis=1)  # (E, 4)
    M = np.zeros((nd, nd))
    rows = np.repeat(edofs[:, :, None], 4, axis=2)
    cols = np.repeat(edofs[:, None, :], 4, axis=1)
    np.add.at(M, (rows, cols), me)

    # Global strain operator G (one row per element Gauss point, one per joint spring), so
    # that K = G^T G and the strain energy of a DOF vector d is |G d|^2 / 2. Energies computed
    # as |G d|^2 do not suffer the eps * |K| cancellation of d^T K d, which matters for
    # near-zero (soft-joint) modes on fine meshes.
    n_el, n_g = gb.shape[0], gb.shape[1]
    joint_idx = np.flatnonzero(is_joint)
    G = np.zeros((n_el * n_g + joint_idx.size, nd))
    grow = np.arange(n_el * n_g).reshape(n_el, n_g)
    np.add.at(
        G, (np.repeat(grow[:, :, None], 4, axis=2), np.repeat(edofs[:, None, :], n_g, axis=1)), gb
    )
    for r, i in enumerate(joint_idx.tolist(), start=n_el * n_g):
        sk = math.sqrt(k_joint[i])
        G[r, s_aft[i]] += sk
        G[r, s_fwd[i]] -= sk
    K = G.T @ G

    # Point masses through the element shape functions (exact m N N^T).
    for p, mass in c.lumped:
        xp = p / L
        e = int(np.clip(np.searchsorted(xn, xp, side="right") - 1, 0, n_nodes - 2))
        xi = min(max((xp - xn[e]) / h[e], 0.0), 1.0)
        nvec, _ = _hermite(np.asarray(xi), h[e])
        dofs = edofs[e]
        M[np.ix_(dofs, dofs)] += (mass / (m_ref * L)) * np.outer(nvec, nvec)

    dofinfo = {
        "x": xn,
        "w": w_dof,
        "fwd": s_fwd,
        "aft": s_aft,
        "stations": station_nodes,
        "G": G,
    }
    return K, M, xn, dofinfo, m_ref, ei_ref


def _rigid_vectors(n_dof: int, xn: np.ndarray, info: Mapping[str, np.ndarray]) -> np.ndarray:
    """Rigid translation (w = 1) and rotation about the nose (w = x, slopes 1), as columns."""
    R = np.zeros((n_dof, 2))
    R[info["w"], 0] = 1.0
    R[info["w"], 1] = xn
    R[info["fwd"], 1] = 1.0
    R[info["aft"], 1] = 1.0
    return R


def _lowest_modes(Gr: np.ndarray, Mr: np.ndarray, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``n_modes`` eigenpairs of ``Kr y = lam Mr y`` with ``Kr = Gr^T Gr`` (semi-definite)
    and ``Mr`` positive definite; vectors Mr-orthonormal.

    ``scipy.linalg.eigh`` alone gives eigenvalues with an absolute error of order
    eps * lam_max (~1e-5 relative on the fundamental of a 200-element mesh, and no accuracy
    at all for a near-zero soft-joint mode). Two steps of shifted inverse subspace iteration
    from its vectors, with Rayleigh-Ritz energies computed as |Gr v|^2, fix both.
    """
    Kr = Gr.T @ Gr
    nr = Kr.shape[0]
    p = min(n_modes + 4, nr)
    lam, y = scipy.linalg.eigh(Kr, Mr, subset_by_index=[0, p - 1])
    round_tol = 1e-10 * float(np.linalg.norm(Kr, 1)) / float(np.min(np.diag(Mr)))
    if np.any(lam < -round_tol):  # Kr is semi-definite by construction
        raise RuntimeError(f"beam_modes: negative eigenvalue {lam.min():.3e} beyond rounding")
    sigma = 0.5 * max(float(lam[0]), 0.0) + 1e-6 * max(float(lam[-1]), 0.0)
    if sigma <= 0.0:
        sigma = 1.0
    chol = scipy.linalg.cho_factor(Kr + sigma * Mr)
    v = y
    for _ in range(2):
        v = scipy.linalg.cho_solve(chol, Mr @ v)
        gv = Gr @ v
        kv = gv.T @ gv
        mv = v.T @ Mr @ v
        lam, z = scipy.linalg.eigh(kv, 0.5 * (mv + mv.T))
        v = v @ z
    return np.clip(lam[:n_modes], 0.0, None), v[:, :n_modes]


def assemble_beam(
    length_m: float,
    mass_per_length_kg_m: Sequence[float] | np.ndarray,
    ei_n_m2: Sequence[float] | np.ndarray,
    *,
    lumped: Sequence[tuple[float, float]] = (),
    joints: Sequence[tuple[float, float]] = (),
) -> BeamModel:
    """Assemble the SI finite-element stiffness and mass matrices (see :func:`beam_modes`)."""
    c = _check_inputs(length_m, mass_per_length_kg_m, ei_n_m2, lumped, joints)
    Kh, Mh, xn, info, m_ref, ei_ref = _assemble_dimensionless(c)
    return _to_si(c.L, Kh, Mh, xn, info, m_ref, ei_ref)


def _dof_scale(n_dof: int, info: Mapping[str, np.ndarray], L: float) -> np.ndarray:
    s = np.ones(n_dof)
    s[info["w"]] = L  # physical w = L * w^, theta = theta^
    return s


def _to_si(
    L: float,
    Kh: np.ndarray,
    Mh: np.ndarray,
    xn: np.ndarray,
    info: Mapping[str, np.ndarray],
    m_ref: float,
    ei_ref: float,
) -> BeamModel:
    n_dof = Kh.shape[0]
    inv_s = 1.0 / _dof_scale(n_dof, info, L)
    K = (ei_ref / L) * (inv_s[:, None] * Kh * inv_s[None, :])
    M = (m_ref * L**3) * (inv_s[:, None] * Mh * inv_s[None, :])
    x_m = xn * L
    return BeamModel(
        stiffness=K,
        mass=M,
        node_x_m=x_m,
        w_dof=info["w"].copy(),
        slope_dof_fwd=info["fwd"].copy(),
        slope_dof_aft=info["aft"].copy(),
        station_nodes=info["stations"].copy(),
        rigid_modes=_rigid_vectors(n_dof, x_m, info),
        length_m=L,
    )


def beam_modes(
    length_m: float,
    mass_per_length_kg_m: Sequence[float] | np.ndarray,
    ei_n_m2: Sequence[float] | np.ndarray,
    *,
    lumped: Sequence[tuple[float, float]] = (),
    joints: Sequence[tuple[float, float]] = (),
    n_modes: int = 4,
) -> Modes:
    """Elastic free-free bending modes of a beam with point masses and rotational-spring joints.

    Args:
        length_m: beam length L, m.
        mass_per_length_kg_m: mass per length, kg/m, at stations spaced uniformly from the nose
            (x = 0, first sample) to the tail (x = L, last sample); linear within each element.
        ei_n_m2: flexural rigidity EI, N m^2, at the same stations; linear within each element.
        lumped: ``(position_m, mass_kg)`` point masses (no rotary inertia), positions from the
            nose in [0, L]; between nodes they are distributed by the Hermite shape functions.
        joints: ``(position_m, stiffness_n_m_rad)`` rotational springs, positions strictly
            inside (0, L); stiffness >= 0 (0 = hinge, ``math.inf`` = rigid).
        n_modes: number of elastic modes to return (>= 1); a mesh too coarse to have that many
            (n_dof - 2, e.g. 2 for a single element) returns all it has.

    Returns:
        :class:`Modes`: ascending frequencies (Hz) of the elastic modes only (the two rigid
        modes are projected out analytically), mass-normalised shapes (phi^T M phi = 1) and
        slopes at the input stations, tail deflection positive.

    Raises:
        ValueError: one line naming the offending argument.
    """
    c = _check_inputs(length_m, mass_per_length_kg_m, ei_n_m2, lumped, joints)
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ValueError(f"n_modes: expected a positive integer, got {n_modes!r}")
    Kh, Mh, xn, info, m_ref, ei_ref = _assemble_dimensionless(c)
    n_dof = Kh.shape[0]
    n_modes = min(int(n_modes), n_dof - 2)  # a coarse mesh has only n_dof - 2 elastic modes

    # Rigid modes are exact null vectors of K; check, then solve in their M-orthogonal complement.
    R = _rigid_vectors(n_dof, xn, info)
    k_norm = float(np.linalg.norm(Kh, 1))
    residual = float(np.linalg.norm(Kh @ R, 1))
    if residual > 1e-9 * k_norm * float(np.linalg.norm(R, 1)):
        raise RuntimeError("beam_modes: rigid-body vectors are not in the stiffness null space")
    Q = scipy.linalg.null_space((Mh @ R).T)  # (n_dof, n_dof - 2), orthonormal columns
    Gr = info["G"] @ Q
    Mr = Q.T @ Mh @ Q
    Mr = 0.5 * (Mr + Mr.T)
    lam, y = _lowest_modes(Gr, Mr, n_modes)
    phi_h = Q @ y  # (n_dof, n_modes), phi_h^T Mh phi_h = 1

    # Back to SI: d = S d^ / sqrt(m_ref L^3) keeps phi^T M phi = 1 with the SI mass matrix.
    L = c.L
    scale = _dof_scale(n_dof, info, L)[:, None] / math.sqrt(m_ref * L**3)
    phi = phi_h * scale
    omega2 = lam * ei_ref / (m_ref * L**4)
    freqs = np.sqrt(omega2) / (2.0 * math.pi)

    st = info["stations"]
    w_st = phi[info["w"][st], :]
    # Sign: tail deflection positive (fallback: largest deflection positive).
    for j in range(n_modes):
        col = phi[info["w"], j]
        ref = w_st[-1, j]
        if abs(ref) <= 1e-8 * float(np.max(np.abs(col))):
            ref = col[int(np.argmax(np.abs(col)))]
        if ref < 0:
            phi[:, j] *= -1.0
    model = _to_si(L, Kh, Mh, xn, info, m_ref, ei_ref)
    return Modes(
        x_m=np.linspace(0.0, L, c.m.size),
        frequencies_hz=freqs,
        shapes=phi[info["w"][st], :].T.copy(),
        slopes=phi[info["fwd"][st], :].T.copy(),
        slopes_aft=phi[info["aft"][st], :].T.copy(),
        dof_shapes=phi.T.copy(),
        model=model,
    )


# --------------------------------------------------------------------------------------------
# Mass properties and calibration
# --------------------------------------------------------------------------------------------


