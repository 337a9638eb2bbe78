"""The virtual rig: the laboratory experiments of docs/model.md §4 done on a built model
(:class:`~beltid.models.build.SimModel`), returning records of the same type the readers return for
measured files (:class:`beltid.io.types.TimeSeries`, channels ``time_s``, ``force_N``,
``disp_<sensor>_m``), so that they go through :mod:`beltid.signal` exactly as measurements do.

* :func:`pluck_release`: the upper span displaced in a triangle and released (belt-weight: the
  weight pulled along the belt axis), the free response at the sensors;
* :func:`shaker_test`: a band-limited Gaussian random force at the excitation point, the forced
  response at the sensors.

The integrators are those of :mod:`beltid.ancf.integrate`; this module only sets them up (step,
output grid) and measures the response.
"""

from __future__ import annotations

import math

import numpy as np

from beltid.defaults import INTEGRATORS
from beltid.errors import InputError
from beltid.io.types import TimeSeries
from beltid.models.build import SimModel, _measure_rows, _normals


def _pluck_state(sm: SimModel, amplitude_m, pluck_at_m):
    """Full coordinates of the released shape: a triangular transverse pluck of the upper span
    (apex ``amplitude_m`` at ``pluck_at_m`` from the left tangent point, zero at both tangent
    points; node positions and slopes), or for the belt-weight specimen the weight pulled along the
    belt axis by ``amplitude_m`` with the belt stretched uniformly."""
    s = sm.system
    q = s.q_ref.copy()
    nn = s.mesh.n_nodes
    Q = q[: 4 * nn].reshape(nn, 4)
    X = s.mesh.node_X
    t, n = _normals(s, s.q_ref, X)
    a = float(amplitude_m)
    if sm.name == "belt-weight":
        L = s.info["length_m"]
        Q[:, 0:2] += (a * X / L)[:, None] * t
        Q[:, 2:4] += (a / L) * t
        return q
    span = s.info["upper_span"]
    lam, L = span["stretch"], span["length_m"]
    d = lam * (X - span["X0"])
    p = float(pluck_at_m)
    inside = (np.asarray(s.node_region) == "upper-span") & (d > 0) & (d < L)
    w = np.where(d < p, a * d / p, a * (L - d) / (L - p))
    dw = np.where(d < p, a / p, -a / (L - p))
    dw = np.where(np.isclose(d, p, rtol=0, atol=1e-12), 0.5 * (a / p - a / (L - p)), dw)
    Q[inside, 0:2] += w[inside, None] * n[inside]
    Q[inside, 2:4] += (lam * dw[inside])[:, None] * n[inside]    # dr/dX = lambda dr/ds
    return q


def _state_matrix_radius(lin):
    """Largest |lambda| of the first-order form (sets the explicit step: RK4 is stable for
    |lambda| h below about 2.6-2.8). The Kelvin-Voigt damping of short elements gives a large real
    eigenvalue, often well above the highest elastic frequency."""
    import scipy.linalg as sla
    from beltid.threads import one_blas_thread

    n = lin.n_dof
    with one_blas_thread():
        MK = sla.solve(lin.M, lin.K_complex.real, assume_a="pos")
        MC = sla.solve(lin.M, lin.C, assume_a="pos")
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-MK, -MC]])
        return float(np.max(np.abs(sla.eigvals(A))))


def _integrate(sm, system, q0, v0, t_end, dt, integrator, f_top_Hz, fs_min_Hz, rho_inf):
    """Run one integrator; output on a uniform grid with at least ``fs_min_Hz`` samples per s.

    Default steps: generalised-alpha min(2e-4, 1/(60 f_top)) s (at least 60 steps per period of
    the highest frequency of interest: period error ~ (w h)^2/12 < 1e-3); RK4 0.9 * 2.5/|lambda|_max
    (stability of the stiffest state-space root); LSODA adaptive, ``dt`` is its output interval.
    ``t_end`` is rounded up to a whole number of output intervals so that the output grid is
    uniform. Returns (IntegrationResult, info dict)."""
    if integrator not in INTEGRATORS:
        raise InputError(f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be a positive time step in s, got {dt!r}")
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"--t-end must be positive (s), got {t_end!r}")
    info = {"integrator": integrator}
    try:
        res, info = _integrate_steps(sm, system, q0, v0, t_end, dt, integrator, f_top_Hz,
                                     fs_min_Hz, rho_inf, info)
    finally:  # the integrators move the stick anchors: put them back at the equilibrium
        sm.system.set_stick_anchors(sm.system.q_ref)
    return res, info


def _integrate_steps(sm, system, q0, v0, t_end, dt, integrator, f_top_Hz, fs_min_Hz, rho_inf, info):
    from beltid.ancf.integrate import generalized_alpha, lsoda, rk4

    dt_out_max = 1.0 / fs_min_Hz
    if integrator == "generalized-alpha":
        h = min(2e-4, 1.0 / (60.0 * f_top_Hz)) if dt is None else float(dt)
        every = max(1, int(dt_out_max / h + 1e-9))
        t_end = math.ceil(t_end / (every * h) - 1e-9) * every * h
        res = generalized_alpha(system, q0, v0, t_end, h, rho_inf=rho_inf, output_every=every)
        info["rho_inf"] = rho_inf
    elif integrator == "rk4":
        if dt is None:
            lam_max = _state_matrix_radius(sm.linear())
            h = 0.9 * 2.5 / lam_max
            info["stability_radius_1_s"] = lam_max
        else:
            h = float(dt)
        every = max(1, int(dt_out_max / h + 1e-9))
        t_end = math.ceil(t_end / (every * h) - 1e-9) * every * h
        res = rk4(system, q0, v0, t_end, h, output_every=every)
    else:
        h_out = dt_out_max if dt is None else float(dt)
        n_out = max(2, int(round(t_end / h_out)) + 1)
        t_eval = np.linspace(0.0, t_end, n_out)
        # rtol 1e-6 on coordinates of O(0.5 m); a tighter rtol multiplies the (already many)
        # steps that the Kelvin-Voigt stiffness forces on LSODA (rtol 1e-8: 5x slower)
        res = lsoda(system, q0, v0, t_end, rtol=1e-6, atol=1e-10, t_eval=t_eval)
        every = None
    info.update(dt_s=res.dt, output_every=every, n_steps=res.n_steps,
                n_force_evals=res.n_force_evals, n_factorizations=res.n_factorizations,
                wall_time_s=res.wall_time, message=res.message)
    return res, info


class _Forced:
    """The system protocol plus a point force ``F(t)`` along a fixed direction (generalised force
    vector ``b`` over the free DOFs); the force does not depend on the state, so the Jacobians are
    the system's."""

    def __init__(self, system, b, force):
        self.system, self.b, self.force = system, b, force
        self.n_dof = system.n_dof
        self._b_full = system.expand_v(b) if hasattr(system, "expand_v") else None

    def kernel_args(self, t):
        """The compiled-residual arguments of the system with the point force added (so the
        implicit integrators take their compiled path, see ancf/kernels.py), or None."""
        ka = getattr(self.system, "kernel_args", None)
        if not callable(ka) or self._b_full is None:
            return None
        return ka(t, extra_force=self._b_full * self.force(t))

    def mass_matrix(self):
        return self.system.mass_matrix()

    def forces(self, q, v, t):
        return self.system.forces(q, v, t) + self.b * self.force(t)

    def force_jacobians(self, q, v, t):
        return self.system.force_jacobians(q, v, t)

    def update_state(self, q, v, t):
        """Commit the system's history variables (penalty-stick anchors) after a step."""
        hook = getattr(self.system, "update_state", None)
        if callable(hook):
            hook(q, v, t)


def _random_force(n, dt, f_hi, rms, seed):
    """Gaussian random force on a grid of step ``dt`` (s), band-limited to (0, f_hi] Hz by zeroing
    FFT bins, scaled to ``rms`` N."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n)
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(n, dt)
    X[(f <= 0) | (f > f_hi)] = 0.0
    y = np.fft.irfft(X, n)
    sd = float(np.std(y))
    return y * (rms / sd) if sd > 0 else y


def pluck_release(sm: SimModel, sensors: dict, *, amplitude_m: float, pluck_at_m, direction: str,
                  t_end: float, dt, integrator: str, f_top_Hz: float, rho_inf: float):
    """Free response of ``sm`` after a pluck (:func:`_pluck_state`) at the material points
    ``sensors`` {name: X} along ``direction``, on a uniform grid of at least
    max(2 kHz, 10 f_top) samples per s. Returns (TimeSeries with ``disp_<name>_m`` in m about the
    equilibrium, integration info dict)."""
    s = sm.system
    q_full0 = _pluck_state(sm, amplitude_m, pluck_at_m)
    C = _measure_rows(sm, list(sensors.values()), direction)
    res, info = _integrate(sm, s, q_full0[s.free], np.zeros(s.n_dof), float(t_end), dt,
                           integrator, f_top_Hz, max(2000.0, 10.0 * f_top_Hz), rho_inf)
    Y = (res.q - s.q_ref[s.free][None, :]) @ C.T                 # (n_t, n_sensors)
    channels = {f"disp_{nm}_m": Y[:, k] for k, nm in enumerate(sensors)}
    ts = TimeSeries(res.t, channels, source="virtual rig: pluck release",
                    provenance={"experiment": "pluck release", "integration": info},
                    tension_N=sm.tension_N)
    return ts, info


def shaker_test(sm: SimModel, b, sensors: dict, *, direction: str, t_end: float, dt,
                integrator: str, f_hi_Hz: float, fs_min_Hz: float, force_rms_N: float, seed: int,
                rho_inf: float):
    """Forced response of ``sm`` to a Gaussian random force band-limited to (0, ``f_hi_Hz``] with
    RMS ``force_rms_N`` (N) acting through the generalised force vector ``b`` (the excitation
    point), integrated from equilibrium. Returns (TimeSeries with ``force_N`` and
    ``disp_<name>_m``, integration info dict)."""
    s = sm.system
    # force samples on a fine grid (<= the integration step), linearly interpolated in time
    h_grid = min(1.0 / (20.0 * f_hi_Hz), 1.0 / fs_min_Hz) if dt is None else min(float(dt), 1.0 / fs_min_Hz)
    n_grid = int(math.ceil(float(t_end) / h_grid)) + 2
    t_grid = np.arange(n_grid) * h_grid
    f_grid = _random_force(n_grid, h_grid, f_hi_Hz, float(force_rms_N), seed)
    forced = _Forced(s, b, lambda t: float(np.interp(t, t_grid, f_grid)))
    res, info = _integrate(sm, forced, s.q0, np.zeros(s.n_dof), float(t_end), dt, integrator,
                           f_hi_Hz, fs_min_Hz, rho_inf)
    C = _measure_rows(sm, list(sensors.values()), direction)
    Y = (res.q - s.q_ref[s.free][None, :]) @ C.T
    channels = {"force_N": np.interp(res.t, t_grid, f_grid),
                **{f"disp_{nm}_m": Y[:, k] for k, nm in enumerate(sensors)}}
    ts = TimeSeries(res.t, channels, source="virtual rig: shaker test",
                    provenance={"experiment": "shaker random force", "integration": info,
                                "force_rms_N": float(force_rms_N), "seed": int(seed)},
                    tension_N=sm.tension_N)
    return ts, info
