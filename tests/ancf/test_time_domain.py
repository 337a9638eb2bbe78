"""Time-domain checks on the ANCF models themselves (the integrators' own tests use small
reference systems): energy of undamped free vibration kept to the integrator's order, and the
linearised modes against the free-response spectrum."""

import numpy as np
import pytest

from beltid.ancf import build_span, modes, span_point, upper_span_frequencies
from beltid.ancf import integrate


def _energy(system, q, v):
    """Kinetic + strain energy (J) of a belt system at free coordinates q, v: 1/2 v^T M v +
    sum_e int EA/2 eps^2 dx (3) + 1/2 e^T K_M e (6). Written here from the element terms, as an
    independent check of the force the integrators see."""
    qf = system.expand(q)
    E = system._E(qf)
    eps = system.elements.strain(E)
    axial = 0.5 * np.sum(system.elements.EA[:, None] * system.elements.wL * eps**2)
    bend = 0.5 * qf @ (system.KM_full @ qf)
    M = system.mass_matrix()
    return 0.5 * v @ (M @ v) + axial + bend


def _plucked_span(n=6, amp=1e-3):
    s = build_span(198.0, 0.515, n, cA=0.0, alpha=0.0, beta=0.0)
    qf = s.expand(s.q0)
    X = s.mesh.node_X
    L = X[-1]
    qf_p = qf.reshape(-1, 4).copy()
    # transverse pluck (a smooth two-mode shape), with consistent slopes
    w = amp * (np.sin(np.pi * X / L) + 0.3 * np.sin(2 * np.pi * X / L))
    dw = amp * (np.pi / L * np.cos(np.pi * X / L) + 0.6 * np.pi / L * np.cos(2 * np.pi * X / L))
    qf_p[:, 1] += w
    qf_p[:, 3] += dw  # y' = dw/dX (w is written as a function of the material coordinate X)
    return s, s.reduce(qf_p.ravel())


def test_energy_is_a_potential_of_the_elastic_force():
    """The energy above is the potential of the system's forces: -dE/dq = f (finite differences)."""
    s, q = _plucked_span()
    v = np.zeros(s.n_dof)
    f = s.forces(q, v, 0.0)
    h = 1e-7
    idx = np.arange(0, s.n_dof, max(1, s.n_dof // 10))
    for i in idx:
        dq = np.zeros(s.n_dof)
        dq[i] = h
        g = (_energy(s, q + dq, v) - _energy(s, q - dq, v)) / (2 * h)
        assert -g == pytest.approx(f[i], rel=1e-5, abs=1e-6 * np.max(np.abs(f)))


@pytest.mark.parametrize("method,order,dts", [("rk4", 4, (2e-6, 1e-6)), ("ga", 2, (4e-5, 2e-5))])
def test_undamped_span_keeps_energy_to_integrator_order(method, order, dts):
    s, q0 = _plucked_span()
    v0 = np.zeros(s.n_dof)
    E0 = _energy(s, q0, v0)
    t_end = 0.01
    drift = []
    for dt in dts:
        if method == "rk4":
            r = integrate.rk4(s, q0, v0, t_end, dt, output_every=int(round(t_end / dt)))
        else:
            # rho_inf = 1 conserves energy exactly only for linear systems; the nonlinear axial
            # term leaves an O(h^2) error that must shrink at second order
            r = integrate.generalized_alpha(s, q0, v0, t_end, dt, rho_inf=0.9,
                                            output_every=int(round(t_end / dt)))
        E = np.array([_energy(s, qq, vv) for qq, vv in zip(r.q, r.v)])
        drift.append(np.max(np.abs(E / E0 - 1)))
    drift = np.array(drift)
    assert drift[-1] < 1e-3
    rate = np.log2(drift[0] / drift[1])
    assert rate > order - 0.7, (drift, rate)


def test_free_response_spectrum_matches_linearised_span_modes():
    """Pluck by 10 um (small enough that the stretching of a 1 mm pluck, +0.3 % here, stays below
    1e-5), integrate 0.2 s with generalised-alpha, extract the frequencies: modes 1 and 2 of the
    6-element span within 0.02 % of its linearised modes."""
    from beltid.signal import extract_frequencies

    s, q0 = _plucked_span(amp=1e-5)
    f_lin = upper_span_frequencies(s, 2)
    r = integrate.generalized_alpha(s, q0, np.zeros(s.n_dof), 0.2, 5e-5, rho_inf=0.9)
    X = span_point(s, 0.3 * 0.515)
    C = s.point_operator([X]).toarray()[1]  # transverse (y) displacement at the sensor
    y = np.array([C @ s.expand(qq) for qq in r.q])
    ext = extract_frequencies(r.t, {"p": y - y.mean()}, n_modes=2)
    f_free = np.sort(ext.frequency_Hz)[:2]
    np.testing.assert_allclose(f_free, f_lin, rtol=2e-4)
