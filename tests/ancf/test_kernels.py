"""The compiled residual kernels (beltid.ancf.kernels) against the numpy reference they replace:
forces of every friction law and contact scheme with damping, stick-anchor updates, the sparse LU
solve, the far-block bound, and whole generalised-alpha runs."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from beltid.ancf import build_belt_weight, build_drive, build_span, integrate, kernels

def test_numba_kernels_are_available():
    """numba is a hard dependency: a failed import is a failure, not a silent skip (unless the
    numpy reference path was asked for with BELTID_KERNELS=numpy)."""
    import os

    if os.environ.get("BELTID_KERNELS", "").lower() == "numpy":
        pytest.skip("BELTID_KERNELS=numpy selects the reference path")
    import numba  # noqa: F401  (the ImportError itself is the failure message)

    assert kernels.AVAILABLE


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300)


def perturbed_drive(friction, scheme="continuous", seed=3, **kw):
    rng = np.random.default_rng(seed)
    s = build_drive(198.0, 16, friction=friction, pulleys="free", contact_damping=80.0,
                    contact_scheme=scheme, contact_points=5 if scheme == "points" else 9,
                    v_reg=0.05, alpha=2.0, beta=1e-5, **kw)
    q = s.q0 + 3e-6 * rng.standard_normal(s.n_dof)
    v = 0.03 * rng.standard_normal(s.n_dof)
    if friction == "penalty-stick":   # some points slide (cap active), some stick
        na = s.contact.anchor.size
        s.contact.anchor = s.contact.anchor + rng.choice([-1, 1], na) * 10 ** rng.uniform(-8, -2, na)
    return s, q, v


@pytest.mark.parametrize("friction", ["none", "regularised", "penalty-stick", "lcp"])
@pytest.mark.parametrize("scheme", ["continuous", "points"])
def test_drive_forces_match_numpy(friction, scheme):
    s, q, v = perturbed_drive(friction, scheme)
    qf, vf = s.expand(q), s.expand_v(v)
    ref = s.forces_full(qf, vf, 0.3, compiled=False)
    fast = s.forces_full(qf, vf, 0.3, compiled=True)
    assert rel(fast, ref) < 1e-10
    # the contact part alone, with partial penetration present (the continuous scheme's edges)
    res = s.contact.evaluate(qf, vf)
    assert res.info["n_active"] > 0
    f = np.zeros(s.n_full)
    s.contact.add_forces(f, qf, vf)
    assert rel(f, res.Q) < 1e-10
    if friction != "lcp":    # forces() in free DOFs: one fused call (kernels.free_forces)
        assert s.kernel_args(0.3) is not None
        assert rel(s.forces(q, v, 0.3), ref[s.free]) < 1e-10


@pytest.mark.parametrize("friction", ["none", "regularised", "penalty-stick", "lcp"])
@pytest.mark.parametrize("scheme", ["continuous", "points"])
def test_contact_stiffness_at_rest_matches_numpy(friction, scheme):
    """kernels.contact_stiffness (the static and modal tangents' contact part) gives the triplets
    of Contact.evaluate(q, 0, jacobians=True).dQdq: the same pairs in the same order and the
    same values, with sliding and sticking points, missing anchors and partial penetration."""
    s, q, _ = perturbed_drive(friction, scheme)
    qf = s.expand(q)
    s.contact.anchor[::7] = np.nan
    ref = s.contact.evaluate(qf, np.zeros(s.n_full), jacobians=True, velocity=False)
    assert ref.info["n_active"] > 0
    r, c, v = s.contact.stiffness_triplets(qf)
    np.testing.assert_array_equal(r, ref.dQdq[0])
    np.testing.assert_array_equal(c, ref.dQdq[1])
    assert rel(v, ref.dQdq[2]) < 1e-10
    # and the system's static tangent takes it (K only, at rest) and equals the numpy tangent
    K = s.force_jacobians_full_base(q, qf, 0.0).toarray()
    tK, _ = s.jacobian_triplets(qf, np.zeros(s.n_full), 0.0)          # numpy, with damping
    from beltid.ancf.system import triplets_to_csr
    assert rel(K, triplets_to_csr(tK, s.free_index, s.n_dof, dense=True)) < 1e-10


def test_span_and_belt_weight_forces_match_numpy():
    rng = np.random.default_rng(1)
    for s in (build_span(198.0, 0.515, 8, alpha=1.0, beta=2e-5, point_masses=[(0.1, 0.02)]),
              build_belt_weight(0.3, 66.4, 4, gravity=True)):
        q = s.q0 + 1e-3 * rng.standard_normal(s.n_dof)
        v = 0.1 * rng.standard_normal(s.n_dof)
        ref = s.forces_full(s.expand(q), s.expand_v(v), 0.0, compiled=False)
        assert rel(s.forces(q, v, 0.0), ref[s.free]) < 1e-10


def test_timed_loads_and_static_springs():
    """Timed point loads go through the fused call (evaluated at t); active static springs use
    the numpy path -- both equal the reference."""
    s = build_span(198.0, 0.515, 6)
    s2 = build_span(198.0, 0.515, 6)
    s2._final = False
    s2.add_point_force(0.2, (0.0, 1.0), 3.0, np.sin)
    s2.finalize()
    q, v = s2.q0, np.zeros(s2.n_dof)
    ref = s2.forces_full(s2.expand(q), s2.expand_v(v), 0.7, compiled=False)[s2.free]
    assert rel(s2.forces(q, v, 0.7), ref) < 1e-10
    assert not np.allclose(s2.forces(q, v, 0.7), s.forces(q, v, 0.7))
    d = build_drive(198.0, 12)
    st = d.with_fixed(friction="none", static_springs=True)
    assert st.kernel_args(0.0) is None
    q = d.q0 + 1e-6
    assert rel(st.forces(q, np.zeros(d.n_dof), 0.0),
               st.forces_full(st.expand(q), st.expand_v(np.zeros(d.n_dof)), 0.0, compiled=False)[st.free]) < 1e-10


def test_anchor_update_matches_numpy():
    s, q, v = perturbed_drive("penalty-stick", seed=5)
    qf, vf = s.expand(q), s.expand_v(v)
    a0 = s.contact.anchor.copy()
    s.contact.update_state(qf, vf, compiled=False)
    a_ref = s.contact.anchor.copy()
    s.contact.anchor = a0.copy()
    s.contact.update_state(qf, vf, compiled=True)
    a_fast = s.contact.anchor.copy()
    near = ~np.isnan(a_fast)
    assert near.any() and (~near).any()      # points out of contact get "no anchor"
    assert np.array_equal(near, ~np.isnan(a_ref))
    assert np.abs(a_fast[near] - a_ref[near]).max() < 1e-10
    # NaN anchors only where no point penetrates, and the forces after the update agree
    g = s.contact.gaps(qf)
    assert np.all(g[~near] <= 0)
    s.contact.anchor = a_fast
    f_fast = s.forces_full(qf, vf, 0.0, compiled=True)
    f_np = s.forces_full(qf, vf, 0.0, compiled=False)
    s.contact.anchor = a_ref
    assert rel(f_fast, f_np) < 1e-10
    assert rel(s.forces_full(qf, vf, 0.0, compiled=False), f_np) < 1e-10


def test_far_block_bound_is_conservative():
    """An element flagged far from the disc has no point within it, for random bent and stretched
    elements placed near the disc."""
    rng = np.random.default_rng(0)
    from beltid.ancf.element import shape_functions
    xi = np.linspace(0, 1, 41)
    R, L = 0.027, 0.02
    N, _, _ = shape_functions(xi, L)
    flagged = 0
    for _ in range(3000):
        p1 = rng.uniform(-0.08, 0.08, 2)
        ang = rng.uniform(0, 2 * np.pi)
        lam = rng.uniform(0.5, 1.99)
        p2 = p1 + lam * L * np.array([np.cos(ang), np.sin(ang)])
        t1 = lam * np.array([np.cos(ang + rng.normal(0, 0.5)), np.sin(ang + rng.normal(0, 0.5))])
        t2 = lam * np.array([np.cos(ang + rng.normal(0, 0.5)), np.sin(ang + rng.normal(0, 0.5))])
        e = np.r_[p1, t1, p2, t2]
        r = N @ e.reshape(4, 2)
        if np.linalg.norm(np.diff(r, axis=0), axis=1).sum() > 1.99 * L:
            continue               # the bound assumes arc length < 2 L (stretch below 2)
        conn = np.arange(8)[None, :]
        if kernels._block_far(e, conn, 0, 0.0, 0.0, R, L):
            flagged += 1
            assert np.linalg.norm(r, axis=1).min() > R
    assert flagged > 500


def test_lu_solve_matches_splu():
    rng = np.random.default_rng(2)
    A = (sp.random(60, 60, density=0.1, random_state=2) + 4 * sp.eye(60)).tocsc()
    lu = splu(A)
    b = rng.standard_normal(60)
    x = np.empty(60)
    kernels.lu_solve(b, x, *kernels.lu_arrays(lu))
    assert rel(x, lu.solve(b)) < 1e-13
    assert rel(A @ x, b) < 1e-10


def test_generalized_alpha_compiled_equals_numpy(monkeypatch):
    """The fused Newton evaluation changes the cost, not the result: the same 200 steps of the
    plucked drive (penalty-stick, anchors updated every step) with and without the kernels."""
    def run():
        s = build_drive(198.0, 16, cA=0.0)
        q0 = s.q0.copy()
        up = np.flatnonzero(s.node_region == "upper-span")
        for k in up:
            q0[s.free_index[4 * k + 1]] += 1e-5 * np.sin(np.pi * (k - up[0] + 1) / (up.size + 1))
        return integrate.generalized_alpha(s, q0, np.zeros(s.n_dof), 0.02, 1e-4, rho_inf=0.9)

    fast = run()
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = run()
    assert fast.n_steps == ref.n_steps == 200
    dq = np.abs(fast.q - ref.q).max()
    motion = np.abs(ref.q - ref.q[0]).max()
    assert dq < 1e-6 * motion


def test_rk4_compiled_equals_numpy(monkeypatch):
    """RK4's compiled accelerations (kernels.free_accel) give the numpy path's trajectory."""
    def run():
        s = build_span(198.0, 0.515, 8, cA=0.0, alpha=1.0)
        q0 = s.q0 + 1e-5 * np.sin(np.arange(s.n_dof))
        return integrate.rk4(s, q0, np.zeros(s.n_dof), 1e-3, 1e-6)

    fast = run()
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = run()
    assert fast.n_force_evals == ref.n_force_evals == 4 * 1000
    assert np.abs(fast.q - ref.q).max() < 1e-9 * np.abs(ref.q - ref.q[0]).max()


def test_forced_system_kernel_args_add_the_point_force():
    """The FRF time method's forced system (a point force F(t) b on the drive) hands the
    integrators compiled-residual arguments that include the force at t."""
    from beltid.models.virtual_rig import _Forced

    s = build_drive(198.0, 12)
    rng = np.random.default_rng(4)
    b = rng.standard_normal(s.n_dof)
    forced = _Forced(s, b, lambda t: 2.0 * np.sin(50.0 * t))
    q = s.q0 + 1e-7 * rng.standard_normal(s.n_dof)
    v = 1e-3 * rng.standard_normal(s.n_dof)
    out = np.empty(s.n_dof)
    kernels.free_forces(out, q, v, *forced.kernel_args(0.013))
    assert rel(out, forced.forces(q, v, 0.013)) < 1e-10
    assert rel(out - s.forces(q, v, 0.013), 2.0 * np.sin(0.65) * b) < 1e-9
