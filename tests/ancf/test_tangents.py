"""Assembled tangents K = -df/dq, C = -df/dv (belt, contact with each friction law, point masses,
springs) against central finite differences of the system forces, and linearise() against them."""

import numpy as np
import pytest

from beltid.ancf import build_drive, build_span, linearise



def fd_jacobians(system, q, v, t=0.0, h=1e-8):
    n = system.n_dof
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for j in range(n):
        d = np.zeros(n)
        d[j] = h
        K[:, j] = -(system.forces(q + d, v, t) - system.forces(q - d, v, t)) / (2 * h)
        C[:, j] = -(system.forces(q, v + d, t) - system.forces(q, v - d, t)) / (2 * h)
    return K, C


def rel_err(A, B):
    return np.abs(A - B).max() / max(np.abs(B).max(), 1e-300)


def test_span_tangent_with_damping_and_point_mass():
    RNG = np.random.default_rng(7)
    s = build_span(198.0, 0.515, 6, alpha=1.5, beta=1e-4, point_masses=[(0.1, 0.02)])
    q = s.q0 + 1e-3 * RNG.standard_normal(s.n_dof)
    v = 0.1 * RNG.standard_normal(s.n_dof)
    K, C = s.force_jacobians(q, v, 0.0)
    Kfd, Cfd = fd_jacobians(s, q, v)
    assert rel_err(K.toarray(), Kfd) < 1e-6
    assert rel_err(C.toarray(), Cfd) < 1e-6


@pytest.mark.parametrize("friction", ["none", "regularised", "penalty-stick"])
def test_drive_tangent_with_contact(friction):
    """Perturbed drive state with moving belt: normal penalty + damping, friction law, pulley dofs."""
    RNG = np.random.default_rng(7)
    s = build_drive(198.0, 12, friction=friction, pulleys="free", contact_damping=50.0,
                    tangential_stiffness=3e8, contact_stiffness=3e8, v_reg=0.05)
    q = s.q0 + 2e-6 * RNG.standard_normal(s.n_dof)
    v = 0.02 * RNG.standard_normal(s.n_dof)
    if friction == "penalty-stick":
        # move the stick anchors so that some points slide (cap active) and some stick
        na = s.contact.anchor.size
        s.contact.anchor = s.contact.anchor + RNG.choice([-1, 1], na) * 10 ** RNG.uniform(-7, -2, na)
    K, C = s.force_jacobians(q, v, 0.0)
    Kfd, Cfd = fd_jacobians(s, q, v, h=1e-9)
    assert rel_err(K.toarray(), Kfd) < 1e-5
    assert rel_err(C.toarray(), Cfd) < 1e-5
    res = s.contact.evaluate(s.expand(q), s.expand_v(v))
    assert res.info["n_active"] > 0
    if friction == "penalty-stick":
        FT, FN = res.info["tangential_force"], res.info["normal_force"]
        on = FN > 0
        sliding = np.isclose(np.abs(FT[on]), 1.2 * FN[on])
        assert sliding.any() and (~sliding).any()   # both branches were exercised


def test_linearise_matches_finite_differences_at_equilibrium():
    s = build_drive(396.0, 16)
    lin = linearise(s)
    Kfd, Cfd = fd_jacobians(s, s.q0, np.zeros(s.n_dof), h=1e-9)
    assert rel_err(lin.K, Kfd) < 1e-5
    assert rel_err(lin.C, Cfd) < 1e-5
    # at the sticking equilibrium the tangent stiffness is symmetric
    assert np.abs(lin.K - lin.K.T).max() < 1e-8 * np.abs(lin.K).max()
