"""Statics on fine meshes (issue 23): the tolerance follows the residual's round-off floor.

The floor estimate eps max|K||x| is checked against the measured change of the residual when every
coordinate moves by one unit in the last place (the independent measurement: no use of the
estimate's formula), and the drive at 384 and 768 elements, which stalled at residuals of 1e-5
to 1e-4 N against a fixed 4e-8..4e-7 N tolerance, now solves, with the slider force setting the
span tension and the two meshes agreeing on the equilibrium.
"""

import numpy as np
import pytest

from beltid.ancf.drive import build_drive
from beltid.ancf.static import ROUNDOFF_FACTOR, roundoff_floor, static_variant


@pytest.mark.parametrize("n", [48, 192])
def test_roundoff_floor_matches_the_residual_change_of_one_ulp(n):
    s0 = build_drive(198.0, n, pulleys="free", solve=False)
    s = static_variant(s0)
    base = s0.q_ref.copy()
    x0 = base[s.free]
    z = np.zeros(s.n_dof)

    def f(x):
        return s.forces_full(s.expand(x, base), s.expand_v(z), 0.0)[s.free]

    r0 = f(x0)
    rng = np.random.default_rng(n)
    measured = np.median([np.linalg.norm(f(x0 * (1 + np.finfo(float).eps / 2 * rng.choice(
        [-1, 1], x0.size))) - r0, np.inf) for _ in range(7)])
    est = roundoff_floor(s.force_jacobians_full_base(x0, base, 0.0), x0)
    assert 0.3 * est < measured < 3.0 * est, (n, measured, est)


@pytest.mark.slow
def test_drive_statics_converge_at_384_and_768_elements():
    got = {}
    for n in (384, 768):
        s = build_drive(198.0, n, pulleys="free", friction="penalty-stick")
        st = s.info["static_state"]
        # converged at the mesh's round-off, not at a tolerance loosened without bound
        assert st.residual_norm <= st.info["tolerance_N"]
        assert st.info["tolerance_N"] <= ROUNDOFF_FACTOR * 3e-4     # N; the floor at 768: 2.4e-4
        T = st.info["tension_N"]
        assert T["upper"] == pytest.approx(198.0, rel=1e-6)
        assert T["lower"] == pytest.approx(198.0, rel=1e-6)
        got[n] = st.info
    # a converged mesh: the equilibrium's penetration changes by < 1e-4 between 384 and 768
    a, b = got[384]["max_penetration_m"], got[768]["max_penetration_m"]
    assert a == pytest.approx(b, rel=1e-4)
