"""The frf-time and frf routes of docs/model.md §4.4: modal damping ratios measured on the
virtual rig.

Per tension: the model (``span``: the nonlinear ANCF span; ``drive``: the two-pulley ANCF drive)
is built in static equilibrium with Rayleigh damping alpha, beta and the transducer mass at the
excitation point (:func:`beltid.models.build.build_model`), a band-limited Gaussian random force
drives it there and the time integration gives the response at the config's sensors
(:func:`beltid.models.virtual_rig.shaker_test`, a :class:`~beltid.io.types.TimeSeries` like a
measured record); then H1 (:func:`beltid.signal.h1.frf_from_timeseries`) and the circle fit
(:func:`beltid.signal.circle_fit.find_mode_bands`, :func:`~beltid.signal.circle_fit.circle_fit_mode`)
exactly as for measured records. The only help the route gets from the model is where to look:
the peak of mode k is searched within +-30 % of the model's undamped frequency of order k (the
drive's FRF also shows pulley and lower-span modes), with a peak height of 5x (not 10x) the
noise floor, since the model says a mode is there.

Record settings: line spacing such that the smallest half-power band of the table at that
tension holds ``LINES_PER_HALF_POWER`` lines (resolution bias of the damping about 4 %, see
:func:`beltid.signal.h1.damping_resolution_bias`), unless ``segment_s`` is given; ``averages``
Hann segments at 50 % overlap; force band up to 1.25 x the analysis band, which ends 25 % above the
highest mode fitted. The random force of each tension has a fixed seed, so repeated evaluations
at other parameters see the same force (smooth in the parameters). The hysteretic-damping
effect acts in the frequency domain only and is not in the time integration (warned).

The frf route (``route="frequency"``) is the same test with the estimate replaced by its
expectation: the exact receptance of the linearised model smoothed by the Hann window's power
kernel on the same lines (:func:`expected_h1`), then the same circle fits. It has no random
error, includes a loss factor, and costs one FRF sweep per tension instead of a time
integration (the drive's reduced sweep, docs/model.md §3); the statics are solved once per
worker and tension, since they do not depend on alpha and beta (:func:`_damped_linearisation`).
What it keeps of the published route is the circle fit's own error: neighbouring and
near-double modes, the window's leakage and its correction, the lines' resolution.

Tensions run in parallel through the executor seam (``jobs``).
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from beltid.errors import InputError
from beltid.executor import Executor

LINES_PER_HALF_POWER = 6.0
DEFAULT_AVERAGES = 6
FORCE_RMS_N = 0.1
SEARCH_FRACTION = 0.3
#: Peak height over the noise floor asked of a peak where the model has a mode (the circle-fit
#: command asks 10x where nothing is known).
SEARCH_SNR = 5.0


def _config_with(cfg_data: dict, values: dict, transducer, *,
                 frequency_domain: bool = False) -> tuple[dict, tuple]:
    """(config dict with alpha, beta and the fit's effect values as its ``[effects]``, extra point
    masses [(kg, m)]): the rig's transducer unless an effect places the masses itself. Effects
    act through their hooks in :func:`beltid.models.build.build_model`; a loss factor
    (``extra_damping``) is left out unless ``frequency_domain``, as the time integration cannot
    include it."""
    from beltid.effects import EffectSet, get_effect

    c = copy.deepcopy(cfg_data)
    c["belt"]["alpha_1_s"] = float(values["alpha"])
    c["belt"]["beta_s"] = float(values["beta"])
    eff: dict = {}
    for k, v in values.items():
        if "." in k:
            name, q = k.split(".", 1)
            eff.setdefault(name, {})[q] = float(v)
    if not frequency_domain:
        eff = {n: d for n, d in eff.items() if get_effect(n).extra_damping is None}
    c["effects"] = eff
    places = EffectSet(list(eff), {}).places_masses()
    extra = () if places or not transducer[0] else ((float(transducer[0]), float(transducer[1])),)
    return c, extra


def _run_tension(task):
    """One virtual shaker test at one tension -> {"records": [(sensor, mode, xi, xi_std, f_Hz)],
    ...}: by time integration, H1 and the circle fit (``route="time"``), or with the expected H1
    in place of the estimated one (``route="frequency"``, :func:`expected_h1`). Module-level so
    that a process pool can pickle it."""
    from beltid.ancf import modes as ancf_modes
    from beltid.ancf import point_vectors, upper_span_frequencies
    from beltid.io.config import Config, number, positions
    from beltid.models.build import build_model

    (cfg_data, extra, model, F, elements, n_modes, xi_min, segment_s, averages, seed,
     integrator, route) = task
    t0 = time.perf_counter()
    cfg = Config(cfg_data)
    memo: dict = {}
    if route == "frequency":
        sm, lin, memo = _damped_linearisation(cfg_data, extra, model, F, elements)
    else:
        sm = build_model(cfg, model, tension_N=F, elements=elements, need_force_point=True,
                         point_masses=extra)
        lin = sm.linear()
    f_model = memo.get(("f_model", n_modes))
    if f_model is None:      # undamped frequencies: M and K only, the same for every alpha, beta
        if model == "drive":
            f_model = np.asarray(upper_span_frequencies(lin, n_modes, method="dominant"))
        else:
            md = ancf_modes(lin, 3 * n_modes + 4)
            f_model = np.sort(np.asarray([f for f, k in zip(md.frequency_Hz, md.kind)
                                          if k == "upper-span-transverse"]))[:n_modes]
        memo[("f_model", n_modes)] = f_model
    if f_model.size < n_modes:
        raise InputError(f"the {model} model at {F:g} N has only {f_model.size} transverse span "
                         f"mode(s); the table asks for {n_modes}")
    bw_min = float(np.min(2.0 * max(xi_min, 1e-4) * f_model))
    seg = float(segment_s) if segment_s else LINES_PER_HALF_POWER / bw_min
    t_end = seg * (1.0 + (averages - 1) * 0.5)
    f_max = 1.25 * float(f_model[-1])
    f_hi = 1.25 * f_max
    f_min = 0.5 * float(f_model[0])
    X_f = sm.span_X(sm.force_at_m, "excitation point")
    sensors = sm.sensor_points(positions(cfg, "rig.sensor_positions_m"), "rig.sensor_positions_m")
    b = point_vectors(lin, X_f, "transverse")[0]
    source = f"virtual rig, {model}, {F:g} N"
    info: dict = {}
    if route == "frequency":
        rows = dict(zip(sensors, point_vectors(lin, list(sensors.values()), "transverse")))
        frfs, info = expected_h1(lin, b, rows, tension_N=F, df_Hz=1.0 / seg, f_min_Hz=f_min,
                                 f_max_Hz=f_max, force_band_Hz=(0.0, f_hi), source=source)
    else:
        from beltid.models.virtual_rig import shaker_test
        from beltid.signal.h1 import frf_from_timeseries

        ts, info = shaker_test(sm, b, sensors, direction="transverse", t_end=t_end, dt=None,
                               integrator=integrator, f_hi_Hz=f_hi,
                               fs_min_Hz=max(2000.0, 8 * f_max),
                               force_rms_N=FORCE_RMS_N, seed=seed,
                               rho_inf=number(cfg, "simulator.rho_inf"))
        ts.source = source
        frfs = frf_from_timeseries(ts, segment_s=seg, f_min_Hz=f_min, f_max_Hz=f_max)
    records, warnings = _circle_fits(frfs, f_model, F)
    return {"records": records, "warnings": list(sm.warnings) + warnings,
            "wall_time_s": time.perf_counter() - t0,
            "integration_s": info.get("wall_time_s"), "segment_s": seg,
            "t_end_s": t_end if route != "frequency" else None, "n_steps": info.get("n_steps"),
            "frf_solver": info.get("frf_solver"), "model_frequency_Hz": f_model.tolist()}


#: Per worker process: the undamped linearisations of the frf route, by everything but alpha and
#: beta (the statics and K, M do not depend on them; C = C_0 + alpha M_B + beta K_M, (7)). At most
#: _UNDAMPED_MAX, the oldest dropped first: a 96-element drive holds about 8 MB of dense matrices.
_UNDAMPED: dict = {}
_UNDAMPED_MAX = 12


def _damped_linearisation(cfg_data: dict, extra, model: str, F: float, elements):
    """(SimModel, LinearModel, memo) of ``model`` at span force ``F`` (N) with the config's
    alpha (1/s), beta (s): the model built and brought to equilibrium without Rayleigh damping
    once per worker and configuration, its damping matrix then C_0 + alpha M_B + beta K_M
    (equation (7); M_B, K_M the belt elements' mass and bending matrices, point masses
    undamped); ``memo`` a dict kept with it for what depends on M and K only."""
    import json

    from beltid.ancf.linearise import LinearModel
    from beltid.io.config import Config
    from beltid.models.build import build_model

    alpha, beta = float(cfg_data["belt"]["alpha_1_s"]), float(cfg_data["belt"]["beta_s"])
    c0 = copy.deepcopy(cfg_data)
    c0["belt"]["alpha_1_s"] = c0["belt"]["beta_s"] = 0.0
    key = json.dumps([c0, [list(m) for m in extra], model, float(F), elements], sort_keys=True,
                     default=str)
    hit = _UNDAMPED.get(key)
    if hit is None:
        sm = build_model(Config(c0), model, tension_N=F, elements=elements, need_force_point=True,
                         point_masses=extra)
        lin0 = sm.linear()
        s = sm.system
        MB = s._M_belt.to_csr(s.free_index, s.n_dof).toarray()
        KM = s._tKM.to_csr(s.free_index, s.n_dof).toarray()
        if len(_UNDAMPED) >= _UNDAMPED_MAX:
            _UNDAMPED.pop(next(iter(_UNDAMPED)))
        hit = _UNDAMPED[key] = (sm, lin0, MB, KM, {})
    sm, lin0, MB, KM, memo = hit
    return sm, LinearModel(lin0.system, lin0.q_full, lin0.M, lin0.K,
                           lin0.C + alpha * MB + beta * KM, lin0.eta), memo


def expected_h1(lin, b, rows: dict, *, tension_N: float, df_Hz: float, f_min_Hz: float,
                f_max_Hz: float, force_band_Hz: tuple, source: str = ""):
    """The expectation of the Hann-windowed Welch H1 (m/N) that a white random force through the
    generalised force vector ``b`` (n_dof,) gives at the sensors ``rows`` {name: response row
    (n_dof,)} of the linearised model ``lin``, on the lines k df_Hz inside [f_min_Hz, f_max_Hz]
    (a mode's half-power band B_r = 2 xi_r f_r wide should hold several lines): the exact
    receptance (docs/model.md §3, :func:`beltid.ancf.frf_vectors`, its reduced sweep on a drive)
    smoothed by the window's power kernel (docs/model.md (14),
    :func:`beltid.signal.h1.hann_power_kernel`). The FRFs
    carry coherence 1 and window "hann", so that the circle fit treats them as it treats a
    measured H1 (the window's leakage included), without the estimate's random error.
    Returns (list of FRF, info with the FRF solver's report)."""
    from beltid.ancf import frf_vectors
    from beltid.io.types import FRF
    from beltid.signal.h1 import hann_power_kernel, kernel_average

    k0, k1 = int(np.ceil(f_min_Hz / df_Hz - 1e-9)), int(np.floor(f_max_Hz / df_Hz + 1e-9))
    lines = np.arange(max(k0, 1), k1 + 1) * df_Hz
    nu, wk = hann_power_kernel(df_Hz)
    f_eval = (lines[:, None] + nu[None, :]).ravel()
    c = np.array(list(rows.values()), float).reshape(len(rows), -1)
    H, solver = frf_vectors(lin, np.abs(f_eval), b[None, :], c, full_output=True)
    H = np.where(f_eval[:, None, None] < 0, H.conj(), H)          # H(-f) = conj H(f)
    H = kernel_average(H[:, :, 0].T, (nu, wk), lines.size)
    frfs = [FRF(lines, H[k], kind="receptance", tension_N=float(tension_N), sensor=name,
                coherence=np.ones(lines.size), source=source, force_band_Hz=tuple(force_band_Hz),
                window="hann")
            for k, name in enumerate(rows)]
    return frfs, {"frf_solver": solver}


def _circle_fits(frfs, f_model, F):
    """Circle fits of modes 1..n of ``frfs`` near the model's frequencies ``f_model`` (Hz), as
    the module docstring says: (records [(sensor, mode, xi, xi_std, f_Hz)], warnings)."""
    from beltid.signal.circle_fit import circle_fit_mode, find_mode_bands

    records, warnings = [], []
    for frf in frfs:
        for k, fk in enumerate(f_model, start=1):
            rng = ((1 - SEARCH_FRACTION) * fk, (1 + SEARCH_FRACTION) * fk)
            try:
                bands = find_mode_bands(frf, None, f_range_Hz=rng, all_candidates=True,
                                        snr=SEARCH_SNR)
                band = min(bands, key=lambda bb: abs(0.5 * (bb[0] + bb[1]) - fk))
                ft = circle_fit_mode(frf, band, mode=k)
            except InputError as exc:
                warnings.append(f"{F:g} N, sensor {frf.sensor}, mode {k}: {exc}")
                records.append((frf.sensor, k, float("nan"), float("nan"), float("nan")))
                continue
            warnings += ft.warnings
            records.append((frf.sensor, k, ft.damping_ratio, ft.damping_ratio_std, ft.frequency_Hz))
    return records, warnings


ROUTES = ("time", "frequency")


class ShakerDampingSolver:
    """Callable ``(values, tension_N, mode, sensor) -> damping ratios`` by the frf-time route
    (``route="time"``) or the frf route (``route="frequency"``: the expected H1 instead of the
    estimated one), module docstring. ``xi_min`` {tension: smallest damping ratio to resolve};
    results cached per (parameters, tension); ``runs`` keeps the per-tension settings and wall
    times."""

    def __init__(self, cfg, model, *, transducer, xi_min: dict, elements=None, jobs=1,
                 segment_s=None, averages=DEFAULT_AVERAGES, seed=0, integrator="generalized-alpha",
                 route="time"):
        if model not in ("span", "drive"):
            raise InputError(f"unknown model {model!r} for the frf-time route", column="--model")
        if route not in ROUTES:
            raise InputError(f"unknown shaker-test route {route!r} (known: {', '.join(ROUTES)})",
                             column="--method")
        if segment_s is not None and not (math.isfinite(segment_s) and segment_s > 0):
            raise InputError(f"--segment-s must be positive, got {segment_s!r}", column="--segment-s")
        if isinstance(averages, bool) or int(averages) != averages or averages < 2:
            raise InputError(f"--averages must be an integer >= 2, got {averages!r}",
                             column="--averages")
        self.cfg_data = copy.deepcopy(dict(cfg))
        self.model = model
        self.transducer = transducer
        self.xi_min = {float(k): float(v) for k, v in xi_min.items()}
        self.elements = elements
        self.segment_s = segment_s
        self.averages = int(averages)
        self.seed = int(seed)
        self.integrator = integrator
        self.route = route
        self.executor = Executor(jobs, desc="shaker tests" if route == "time" else "model FRFs")
        self.cache: dict = {}
        self.runs: list = []
        self.warnings: list = []

    def __call__(self, values, tension_N, mode, sensor):
        F = np.asarray(tension_N, float)
        mode = np.asarray(mode, int)
        key = tuple(sorted((k, float(v)) for k, v in values.items()))
        Fs = [float(x) for x in dict.fromkeys(F.tolist())]
        todo = [x for x in Fs if (key, x) not in self.cache]
        if todo:
            cdata, extra = _config_with(self.cfg_data, values, self.transducer,
                                        frequency_domain=self.route == "frequency")
            n = int(mode.max())
            tasks = [(cdata, extra, self.model, x, self.elements, n, self.xi_min.get(x, 1e-3),
                      self.segment_s, self.averages, self.seed + i, self.integrator, self.route)
                     for i, x in enumerate(todo)]
            for x, out in zip(todo, self.executor.map(_run_tension, tasks)):
                self.cache[(key, x)] = out
                self.runs.append({"tension_N": x, **{k: out[k] for k in (
                    "wall_time_s", "integration_s", "segment_s", "t_end_s", "n_steps",
                    "frf_solver", "model_frequency_Hz")}})
                self.warnings += [w for w in out["warnings"] if w not in self.warnings]
        res = np.full(F.shape, np.nan)
        sens = np.asarray(sensor, dtype=object) if sensor is not None else None
        for i, (x, m) in enumerate(zip(F.tolist(), mode.tolist())):
            recs = self.cache[(key, x)]["records"]
            if sens is not None and sens[i]:
                vals = [r[2] for r in recs if r[0] == sens[i] and r[1] == m]
            else:   # no sensor named: the first configured sensor
                vals = [r[2] for r in recs if r[1] == m][:1]
            if vals:
                res[i] = vals[0]
        return res

    def close(self):
        self.executor.close()


__all__ = ["ShakerDampingSolver", "expected_h1", "ROUTES", "LINES_PER_HALF_POWER",
           "DEFAULT_AVERAGES"]
