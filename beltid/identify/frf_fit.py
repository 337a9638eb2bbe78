"""EI, Rayleigh alpha and beta (and enabled effects) fitted directly to complex FRFs.

Every measured receptance H_m (docs/data.md §3: one FRF per tension and sensor) is compared with
a model receptance H (force at the excitation point ``rig.excitation_position_m`` from the left
tangent point, response at the sensor's position ``rig.sensor_positions_m``, measured from the
right end), over all tensions and sensors at once, by least squares on the complex logarithm.
The models: ``span``, the damped FE span of :mod:`beltid.models.span_frf` (exact derivatives in
EI, alpha, beta); ``drive``, the two-pulley ANCF drive linearised about its static equilibrium,
:mod:`beltid.models.drive_frf` (exact derivatives in alpha, beta, eta; EI by a forward difference
of two static equilibria, the drives of every tension prepared and evaluated in parallel through
the executor seam). The residual

    r = w * log(H_m / H) = w * (ln|H_m/H| + i angle(H_m/H))          (real and imaginary parts)

A resonance peak and the quiet line between two peaks then weigh alike (a relative, not an
absolute, misfit), and the phase counts as much as the magnitude. Where the FRF carries its
coherence gamma^2, the line weight is w = sqrt(gamma^2 / (1 - gamma^2)), the inverse of the
standard deviation of ln|H1| from Welch averaging up to a common factor (Bendat & Piersol); the
scale is estimated from the residuals (reduced chi-square), so the 1-sigma uncertainties and the
correlations follow from the Jacobian (:mod:`beltid.identify.lsq`).

Start values come from circle fits of every FRF (:mod:`beltid.signal.circle_fit`): EI by linear
least squares of equation (11) on the circle-fit natural frequencies, alpha and beta by
non-negative least squares of xi = alpha/(2 omega) + beta omega_b^2/(2 omega) on their damping
ratios (docs/model.md §4.4); the config's values where no circle fit succeeds. For the drive these
are the same span estimates (equation (11) is only close to the drive, so the fit moves further);
``starts`` may instead come from stored fit-ei / fit-rayleigh runs (:func:`beltid.api.fit_frf`).
"""

from __future__ import annotations

import numpy as np

from beltid import units
from beltid.effects import EffectSet, effect_parameters, get_effect
from beltid.errors import ConvergenceError, InputError
from beltid.identify import discretisation, lsq
from beltid.identify.span_ei import ParamSpec, effect_context
from beltid.models.span_frf import span_receptance, span_receptance_derivatives
from beltid.result import FitResult, Parameter, Table
from beltid.signal.h1 import kernel_average

MODELS = ("span", "drive")
DB = 20.0 / np.log(10.0)          # dB per neper
MAX_COHERENCE = 0.999             # coherence clipped below 1 for the weight
BOUNDS = {"alpha": 1e3, "beta": 1e-2}   # upper bounds (1/s, s)
TOL = 1e-8                        # xtol = ftol = gtol: parameters to ~1e-8, far below their 1-sigma
#: Lines of lower coherence are not fitted (default of ``--min-coherence``): the circle fit's
#: trusted coherence, below which H1 is more noise than response (random error of |H1| over
#: 10 Welch averages: 0.22 at gamma^2 = 0.5, 0.7 at 0.1).
MIN_COHERENCE = 0.5


class FRFSet:
    """Validated FRFs of one fit: receptances, sensor positions, line weights and file lines.

    Lines used (issue 23): those inside one of ``bands`` [(lo, hi) Hz] when given, and, where an
    FRF carries its coherence, those of coherence >= ``min_coherence`` (default
    :data:`MIN_COHERENCE`; outside the force's band H1 is noise of low coherence, which a
    coherence weight alone does not keep out of a log-residual fit). Lines used outside the
    force spectrum's band (``FRF.force_band_Hz``, written by ``beltid frf``) are warned about."""

    def __init__(self, frfs, cfg, lines=None, model="span", bands=None, min_coherence=None):
        from beltid.io.config import positions
        from beltid.signal.circle_fit import convert_frf

        frfs = list(frfs)
        if not frfs:
            raise InputError("no FRF to fit")
        lines = list(lines) if lines is not None else [None] * len(frfs)
        self.ctx_warnings = []
        self.excluded = []
        frfs, lines = self._select(frfs, lines, bands, MIN_COHERENCE if min_coherence is None
                                   else float(min_coherence))
        self.ctx = effect_context(cfg, model, self.ctx_warnings)
        L = self.ctx["span_m"]
        xf = self.ctx["excitation_m"]
        if _at_pin(xf, L):
            raise InputError(f"the excitation point rig.excitation_position_m = {xf:g} m is at a pin "
                             "of the span, where a force moves nothing (the model FRF is zero); "
                             "give the shaker's position, e.g. --set rig.excitation_position_m=0.03",
                             column="rig.excitation_position_m")
        sensors = positions(cfg, "rig.sensor_positions_m")
        self.sensor_positions_m = {str(k): float(v) for k, v in sensors.items()}  # from the right
        self.frfs, self.x_s, self.w, self.lines = [], [], [], []
        for fr, ln in zip(frfs, lines):
            row0 = int(ln[0]) if ln is not None and len(ln) else None
            if fr.tension_N is None:
                raise InputError(f"FRF '{fr.label}' has no tension: give a tension_N column (or "
                                 "the tension in the UFF ID lines)", path=fr.source,
                                 column="tension_N", row=row0)
            if fr.sensor is None or str(fr.sensor) not in sensors:
                what = "has no sensor" if fr.sensor is None else f"sensor '{fr.sensor}' has no position"
                raise InputError(f"FRF at {fr.tension_N:g} N: {what} in config "
                                 f"rig.sensor_positions_m (known: {', '.join(sensors)})",
                                 path=fr.source, column="sensor", row=row0)
            x = L - sensors[str(fr.sensor)]
            if not 0.0 <= x <= L or _at_pin(x, L):
                raise InputError(f"sensor '{fr.sensor}' at {sensors[str(fr.sensor)]:g} m from the "
                                 f"right end is not inside the {L:g} m span (config "
                                 "rig.sensor_positions_m)", column="rig.sensor_positions_m")
            if len(fr.frequency_Hz) < 5:
                raise InputError(f"FRF '{fr.label}' has {len(fr.frequency_Hz)} lines; a fit needs "
                                 "at least 5", path=fr.source, column="frequency_Hz", row=row0)
            H = (convert_frf(fr.frequency_Hz, fr.H, fr.kind, "receptance")
                 if fr.kind != "receptance" else np.asarray(fr.H, dtype=complex))
            bad = ~(np.isfinite(H) & (np.abs(H) > 0))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise InputError(f"FRF '{fr.label}': H = {H[i]:.3g} at {fr.frequency_Hz[i]:g} Hz has "
                                 "no logarithm (zero or undefined); remove the line",
                                 path=fr.source, column="re",
                                 row=int(ln[i]) if ln is not None else None)
            w = np.ones(len(H))
            if fr.coherence is not None:
                g = np.clip(np.asarray(fr.coherence, dtype=float), 0.0, MAX_COHERENCE)
                w = np.sqrt(g / (1.0 - g))
                if not np.any(w > 0):
                    raise InputError(f"FRF '{fr.label}': the coherence is zero on every line",
                                     path=fr.source, column="coherence", row=row0)
                w = w / np.median(w[w > 0])
            self.frfs.append(_with_H(fr, H))
            self.x_s.append(float(x))
            self.w.append(w)
            self.lines.append(ln)
        self.excitation_m = float(xf)
        # one model evaluation per tension, on the union of its FRFs' lines
        self.groups = []
        self.kernels = []
        for F in sorted({float(fr.tension_N) for fr in self.frfs}):
            ks = [k for k, fr in enumerate(self.frfs) if float(fr.tension_N) == F]
            f_all = np.unique(np.concatenate([self.frfs[k].frequency_Hz for k in ks]))
            idx = [np.searchsorted(f_all, self.frfs[k].frequency_Hz) for k in ks]
            self.groups.append((F, f_all, ks, idx))
            self.kernels.append(_welch_kernel([frfs[k] for k in ks]))

    @property
    def n_lines(self) -> int:
        return int(sum(len(fr.H) for fr in self.frfs))

    def _select(self, frfs, lines, bands, min_coherence):
        """The lines of each FRF that the fit uses (class docstring); what was left out goes
        to ``self.excluded`` and a warning."""
        from dataclasses import replace

        out, out_lines = [], []
        for fr, ln in zip(frfs, lines):
            f = np.asarray(fr.frequency_Hz, dtype=float)
            keep = np.ones(f.size, bool)
            if bands:
                keep = np.zeros(f.size, bool)
                for lo, hi in bands:
                    keep |= (f >= lo) & (f <= hi)
            n_band = int(keep.sum())
            low = np.zeros(f.size, bool)
            if fr.coherence is not None and min_coherence > 0:
                low = np.asarray(fr.coherence, dtype=float) < min_coherence
                keep &= ~low
            row0 = int(ln[0]) if ln is not None and len(ln) else None
            if keep.sum() < 5:
                why = (f"{n_band} line(s) in the band(s) " if bands else "") + (
                    f"{int((~low).sum())} of coherence >= {min_coherence:g}"
                    if fr.coherence is not None else "")
                raise InputError(f"FRF '{fr.label}': only {int(keep.sum())} line(s) left to fit "
                                 f"({why.strip()}); a fit needs at least 5: widen --band or "
                                 "lower --min-coherence", path=fr.source, column="frequency_Hz",
                                 row=row0)
            self.excluded.append({"tension_N": fr.tension_N, "sensor": fr.sensor,
                                  "lines": int(f.size), "used": int(keep.sum()),
                                  "outside_bands": int(f.size - n_band),
                                  "low_coherence": int((low & (n_band > 0)).sum())})
            if int((~keep).sum()):
                self.ctx_warnings.append(
                    f"FRF '{fr.label}': {int(keep.sum())} of {f.size} lines fitted"
                    + (f" ({f.size - n_band} outside --band" if bands else " (")
                    + (f"{', ' if bands else ''}{int((low & keep | low).sum())} of coherence "
                       f"below {min_coherence:g}" if low.any() else "") + ")")
            fb = fr.force_band_Hz
            if fb is not None:
                outside = keep & ((f < fb[0]) | (f > fb[1]))
                if outside.any():
                    self.ctx_warnings.append(
                        f"FRF '{fr.label}': {int(outside.sum())} fitted line(s) lie outside the "
                        f"force spectrum's band {fb[0]:.4g} to {fb[1]:.4g} Hz, where the force "
                        "did not excite the structure; restrict the fit with --band")
            coh = None if fr.coherence is None else np.asarray(fr.coherence)[keep]
            out.append(replace(fr, frequency_Hz=f[keep], H=np.asarray(fr.H)[keep], coherence=coh))
            out_lines.append(None if ln is None else np.asarray(ln)[keep])
        return out, out_lines


#: Variance factor of a parameter fitted over Hann-windowed Welch lines (see :func:`_fit_frf`).
HANN_LINE_INFLATION = 1.0 + 2.0 * (2.0 / 3.0 + 1.0 / 6.0)


def _welch_kernel(frfs):
    """(offsets in Hz, weights) of the expected Welch H1 at a line, E[H1](f) = sum_j w_j
    H(f + nu_j), for FRFs estimated from time series by Welch averaging with the Hann window
    (their ``window`` says so, as ``beltid frf`` writes it; and they carry a coherence), or None:
    :func:`beltid.signal.h1.hann_power_kernel` at their median line spacing. Fitting
    the exact receptance to H1 instead puts the smoothing into the damping: on the example
    shaker record (0.3 Hz lines, mode 1 with 1.5 lines per half-power band) alpha came out
    3.04 +- 0.08 1/s and beta 1.73e-4 +- 0.02e-4 s against 2.8 and 1.8e-4 (issue 23)."""
    # only where the FRF says it is a Hann-windowed Welch estimate (beltid frf writes the window):
    # an FRF from elsewhere, with a coherence but other lines, must not be smoothed (measured:
    # independent 2.4 Hz lines of a modal sum were fitted 40 sigma off)
    if any(fr.coherence is None or str(getattr(fr, "window", "") or "").lower() != "hann"
           for fr in frfs):
        return None
    dfs = [np.diff(np.asarray(fr.frequency_Hz, float)) for fr in frfs if len(fr.frequency_Hz) > 2]
    if not dfs:
        return None
    df = float(np.median(np.concatenate(dfs)))
    if not df > 0:
        return None
    from beltid.signal.h1 import hann_power_kernel

    return hann_power_kernel(df)


def _with_H(fr, H):
    from dataclasses import replace

    return replace(fr, H=H, kind="receptance")


def _at_pin(x, L) -> bool:
    return bool(abs(x) <= 1e-9 * L or abs(L - x) <= 1e-9 * L)


def frf_lines(path):
    """File line numbers of each FRF's rows of an FRF table, in :func:`beltid.io.read_frf` order
    (None for UFF files), so that errors can name the row."""
    if str(path).lower().endswith((".uff", ".unv")) or str(path) == "-":
        return None
    from beltid.io import read_csv

    tb = read_csv(path)
    n = len(tb.lines)
    F = tb.numeric("tension_N") if tb.has("tension_N") else [None] * n
    s = tb.text("sensor")
    s = s if s is not None else [None] * n
    order, rows = [], {}
    for i, key in enumerate(zip(F, s)):
        if key not in rows:
            order.append(key)
            rows[key] = []
        rows[key].append(i)
    return [np.asarray(tb.lines)[rows[k]] for k in order]


# ---- the model ------------------------------------------------------------------------------------

def parameter_specs(effects: dict, cfg, ctx, starts: dict) -> tuple[list[ParamSpec], dict]:
    """EI, alpha, beta and the enabled effects' parameters (frequency or damping ones)."""
    EI0, a0, b0 = starts["EI"], starts["alpha"], starts["beta"]
    # bounds: EI within a factor 100 below its start up to fit-ei's 10 N m^2/rib; alpha and beta
    # up to 1e3 1/s and 1e-2 s (the published 5PK1200 values are 2.8 1/s and 1.8e-4 s). A model
    # that cannot place the peaks otherwise drifts to an overdamped, nearly bendless span.
    specs = [ParamSpec("EI", EI0, EI0 / 100, 10.0, units.unit_of("EI"), True, EI0 or 1e-3),
             ParamSpec("alpha", a0, 0.0, BOUNDS["alpha"], units.unit_of("alpha"), False,
                       max(a0, 1.0)),
             ParamSpec("beta", b0, 0.0, BOUNDS["beta"], units.unit_of("beta"), False,
                       max(b0, 1e-6))]
    fixed = {}
    for name, given in effects.items():
        eff = get_effect(name)
        q = "frequency" if "frequency" in eff.quantities else "damping"
        free, fx = effect_parameters({name: given}, ctx, q)
        fixed.update(fx)
        specs += [ParamSpec(p.name, p.start, p.lower, p.upper, p.unit, False, p.typical)
                  for p in free]
    return specs, fixed


def model_frfs(data: FRFSet, values: dict, effects, n_elements=24, derivatives=False,
               drive=None):
    """Model receptance (m/N) of every FRF of ``data`` for parameter ``values`` (per-rib EI,
    alpha, beta, effect parameters by JSON name); NaN arrays where the model is undefined. With
    ``derivatives``: also {"EI" (per rib), "alpha", "beta": list of dH per FRF} (span: exact;
    drive: EI by forward difference). ``n_elements``: FE elements of the span model; ``drive``: a
    :class:`beltid.models.drive_frf.DriveFRFModel` to use the linearised drive instead."""
    ctx = data.ctx
    es = EffectSet(list(effects), values, ctx)
    EI = units.to_whole_belt(values["EI"], ctx["ribs"])
    dEI = units.to_whole_belt(1.0, ctx["ribs"])  # d EI_whole / d EI_per_rib
    if drive is not None:
        return _drive_frfs(data, values, es, drive, EI, dEI, derivatives)
    k, masses, eta = es.end_springs(), es.point_masses(), es.extra_damping()
    out, der = _empty(data)
    kernels = getattr(data, "kernels", None) or [None] * len(data.groups)
    for (F, f_all, ks, idx), kern in zip(data.groups, kernels):
        Feff = float(np.asarray(es.effective_tension(np.array([F])))[0])
        if not Feff > 0:
            _undefined(out, der, data, ks)
            continue
        kw = dict(tension_N=Feff, span_m=ctx["span_m"], rho_kg_m=ctx["rho_kg_m"], EI_Nm2=EI,
                  alpha_1_s=values["alpha"], beta_s=values["beta"], force_at_m=data.excitation_m,
                  response_at_m=[data.x_s[kk] for kk in ks], k_theta=k, masses=masses, eta=eta,
                  n_elements=n_elements)
        f_eval = f_all if kern is None else np.abs((f_all[:, None] + kern[0][None, :]).ravel())
        if derivatives:
            H, dH = span_receptance_derivatives(f_eval, **kw)
        else:
            H, dH = span_receptance(f_eval, **kw), None
        if kern is not None:
            # H1 from Welch averages is the receptance smoothed by the window (_welch_kernel)
            H = kernel_average(H, kern, f_all.size)
            if dH is not None:
                dH = {nm: kernel_average(v, kern, f_all.size) for nm, v in dH.items()}
        _scatter(out, der, ks, idx, H, dH, dEI)
    return (out, der) if derivatives else out


def _empty(data):
    """The per-FRF lists of model receptances and of their derivatives, to be filled."""
    n = len(data.frfs)
    return [None] * n, {nm: [None] * n for nm in ("EI", "alpha", "beta")}


def _undefined(out, der, data, ks):
    """FRFs ``ks`` of a tension where the model is undefined (effective tension <= 0): NaN
    receptances, zero derivatives."""
    for kk in ks:
        out[kk] = np.full(len(data.frfs[kk].H), np.nan + 0j)
        for nm in der:
            der[nm][kk] = np.zeros(len(data.frfs[kk].H), complex)


def _scatter(out, der, ks, idx, H, dH, dEI):
    """One tension's model receptances H (n_sensors, n_lines) and their derivatives into the
    per-FRF lists ``out``/``der`` (FRF kk takes sensor row j at its lines ii); d/d EI per rib."""
    for j, (kk, ii) in enumerate(zip(ks, idx)):
        out[kk] = H[j, ii]
        if dH is not None:
            der["EI"][kk] = dEI * dH["EI"][j, ii]
            der["alpha"][kk] = dH["alpha"][j, ii]
            der["beta"][kk] = dH["beta"][j, ii]


def _drive_frfs(data, values, es, drive, EI, dEI, derivatives):
    """:func:`model_frfs` with the linearised drive: one request per tension (its FRFs' lines and
    sensors), all tensions at once through ``drive``."""
    out, der = _empty(data)
    Feff = np.asarray(es.effective_tension(np.array([g[0] for g in data.groups])), dtype=float)
    requests, live = [], []
    for (F, f_all, ks, idx), Fe in zip(data.groups, Feff):
        if not Fe > 0:
            _undefined(out, der, data, ks)
            continue
        requests.append((float(Fe), f_all, [str(data.frfs[kk].sensor) for kk in ks]))
        live.append((ks, idx))
    got = drive.receptances(requests, EI_Nm2=EI, alpha_1_s=values["alpha"],
                            beta_s=values["beta"], eta=es.extra_damping(),
                            masses=es.point_masses(), derivatives=derivatives) if requests else []
    for (ks, idx), g in zip(live, got):
        H, dH = g if derivatives else (g, None)
        _scatter(out, der, ks, idx, H, dH, dEI)
    return (out, der) if derivatives else out


def log_residual(data: FRFSet, model) -> np.ndarray:
    """w * [Re, Im] of log(H_m / H) over every line of every FRF (the fit's residual vector)."""
    parts = []
    for fr, Hm, w in zip(data.frfs, model, data.w):
        z = np.log(fr.H / Hm)
        parts += [w * z.real, w * z.imag]
    return np.concatenate(parts)


# ---- start values ---------------------------------------------------------------------------------

def start_values(data: FRFSet, cfg) -> dict:
    """EI (per rib), alpha, beta from circle fits of every FRF (module docstring); the config's
    values where the circle fits give none. Returns the values and what they came from."""
    from beltid.signal.circle_fit import circle_fit

    ctx = data.ctx
    L, rho, ribs = ctx["span_m"], ctx["rho_kg_m"], ctx["ribs"]
    out = {"EI": float(cfg["belt"]["EI_Nm2_per_rib"]), "alpha": float(cfg["belt"]["alpha_1_s"]),
           "beta": float(cfg["belt"]["beta_s"]), "source": "config", "circle_fit": []}
    try:
        fits = circle_fit(data.frfs)
    except (InputError, ConvergenceError) as exc:
        out["note"] = f"circle fits failed ({exc}); started from the config"
        return out
    pts = []
    for c in fits:
        if c.tension_N is None or not (np.isfinite(c.frequency_Hz) and c.frequency_Hz > 0):
            continue
        f1 = np.sqrt(c.tension_N / rho) / (2 * L)
        i = max(1, int(round(c.frequency_Hz / f1)))
        pts.append((c.tension_N, i, c.frequency_Hz, c.damping_ratio))
        out["circle_fit"].append({"tension_N": c.tension_N, "sensor": c.sensor, "mode": i,
                                  "frequency_Hz": c.frequency_Hz, "damping_ratio": c.damping_ratio})
    if not pts:
        out["note"] = "no circle fit succeeded; started from the config"
        return out
    F, i, f, xi = (np.array(v, dtype=float) for v in zip(*pts))
    X = (np.pi * i**2 / (2 * L**2)) ** 2
    y = rho * f**2 - F * i**2 / (4 * L**2)
    EI = float(X @ y / (X @ X))
    if np.isfinite(EI) and EI > 0:
        out["EI"] = units.to_per_rib(EI, ribs)
    EIw = units.to_whole_belt(out["EI"], ribs)
    w = 2 * np.pi * f
    wb2 = EIw * (i * np.pi / L) ** 4 / rho
    ok = np.isfinite(xi) & (xi > 0)
    if ok.sum() >= 1:
        from scipy.optimize import nnls

        A = np.column_stack([np.ones(ok.sum()), wb2[ok]]) / (2 * w[ok, None])
        s = np.array([1.0, 1.0 / max(np.median(wb2[ok]), 1e-30)])  # column scaling
        sol, _ = nnls(A * s, xi[ok])
        a, b = sol * s
        if np.isfinite(a) and np.isfinite(b):
            out["alpha"], out["beta"] = float(a), float(b)
    out["source"] = "circle fit"
    return out


# ---- the fit --------------------------------------------------------------------------------------

def noise_estimate(data: FRFSet) -> np.ndarray:
    """1-sigma of 20 log10|H| per line (dB) from the scatter of second differences of ln|H|
    along frequency (robust: median absolute value; white noise gives Var = 6 sigma^2), scaled
    per line by the coherence weight."""
    d2 = np.concatenate([np.diff(np.log(np.abs(fr.H)), 2) for fr in data.frfs])
    s = 1.4826 * float(np.median(np.abs(d2))) / np.sqrt(6.0) * DB
    w = np.concatenate(data.w)
    return s / np.where(w > 0, w, np.nan)


def fit_frf(frfs, cfg, effects: dict | None = None, *, model: str = "span", lines=None,
            n_elements: int = 24, data: FRFSet | None = None, starts: dict | None = None,
            command: str = "fit-frf", elements: int | None = None, jobs: int = 1,
            drive=None) -> FitResult:
    """Least-squares fit of EI, alpha, beta and the enabled effects to complex FRFs (module
    docstring). ``lines``: per FRF the file line numbers of its rows (error messages);
    ``n_elements``: FE elements of the span model; ``elements``: belt elements of the drive
    (default ``simulator.elements``); ``jobs``: drive tensions in parallel processes; ``drive``:
    a :class:`beltid.models.drive_frf.DriveFRFModel` to reuse (its cache of static equilibria,
    e.g. over the refits of a diagnosis; the caller closes it).

    Runs with single-threaded BLAS: the span's matrices are small (96 x 96 state space), where
    threads only cost (on a loaded 2-core machine, 20x)."""
    from beltid.threads import one_blas_thread

    own = None
    if model == "drive" and drive is None:
        data = FRFSet(frfs, cfg, lines, model) if data is None else data
        drive = own = drive_model(data, cfg, elements=elements, jobs=jobs)
    try:
        with one_blas_thread():
            return _fit_frf(frfs, cfg, effects, model=model, lines=lines, n_elements=n_elements,
                            data=data, starts=starts, command=command, drive=drive)
    finally:
        if own is not None:
            own.close()


def drive_model(data: FRFSet, cfg, *, elements=None, jobs=1):
    """The linearised drive of a fit: force at ``data``'s excitation point, its sensors;
    ``elements`` belt elements (default ``simulator.elements``), ``jobs`` processes."""
    from beltid.models.drive_frf import DriveFRFModel

    return DriveFRFModel(cfg, force_at_m=data.excitation_m, sensors=data.sensor_positions_m,
                         elements=elements, jobs=jobs)


def _fit_frf(frfs, cfg, effects, *, model, lines, n_elements, data, starts, command, drive):
    if model not in MODELS:
        raise InputError(f"unknown model '{model}' for fit-frf (known: {', '.join(MODELS)})",
                         column="--model")
    effects = dict(effects or {})
    data = FRFSet(frfs, cfg, lines, model) if data is None else data
    starts = start_values(data, cfg) if starts is None else starts
    specs, fixed = parameter_specs(effects, cfg, data.ctx, starts)
    names = [s.name for s in specs]
    ribs = data.ctx["ribs"]
    n_res = 2 * data.n_lines
    drive = drive if model == "drive" else None
    last = {}      # the drive's last evaluation with derivatives, reused by the Jacobian

    def evaluate(x, derivatives):
        values = {**fixed, **dict(zip(names, x))}
        key = tuple(np.asarray(x, dtype=float).tolist())
        if last.get("key") == key:
            return last["value"] if derivatives else last["value"][0]
        got = model_frfs(data, values, effects, n_elements, derivatives=derivatives, drive=drive)
        if derivatives:
            last.update(key=key, value=got)
        return got

    def neg_residual(x, for_jacobian=False):
        # the drive: the derivatives (alpha, beta exact; EI two statics) come with the residual
        # of an accepted point anyway, so they are computed with it and reused by jacobian()
        want = drive is not None and not for_jacobian
        got = evaluate(x, want)
        r = log_residual(data, got[0] if want else got)
        return np.where(np.isfinite(r), -r, 1e6)

    def jacobian(x):
        """d(-r)/dx: exact for alpha, beta (and EI on the span); forward differences for EI on
        the drive (two static equilibria) and for effect parameters."""
        H, dH = evaluate(x, True)
        base = -log_residual(data, H)
        J = np.empty((n_res, len(names)))
        for j, (name, sp) in enumerate(zip(names, specs)):
            if name in dH:
                cols = []
                for Hk, dk, w in zip(H, dH[name], data.w):
                    z = dk / Hk
                    cols += [w * z.real, w * z.imag]
                J[:, j] = np.concatenate(cols)
            else:
                h = 1e-6 * max(abs(x[j]), sp.typical or 1.0)
                if x[j] + h > sp.upper:
                    h = -h
                xp = np.array(x, dtype=float)
                xp[j] += h
                J[:, j] = (neg_residual(xp, for_jacobian=True) - base) / h
        return np.where(np.isfinite(J), J, 0.0)

    x0 = np.clip([s.start for s in specs], [s.lower for s in specs], [s.upper for s in specs])
    res = lsq.fit(neg_residual, x0, np.zeros(n_res), names=names,
                  lower=[s.lower for s in specs], upper=[s.upper for s in specs],
                  x_scale=[s.typical for s in specs], jac=jacobian, tol=TOL)
    values = {**fixed, **dict(zip(names, res.x))}
    model_H = evaluate(res.x, False)
    ok, msg = res.success, res.message
    if not all(np.all(np.isfinite(h)) for h in model_H):
        ok, msg = False, "model FRF became undefined (non-positive effective tension)"
    params = {}
    # Welch lines of a Hann window are correlated (complex noise of neighbouring lines: 2/3,
    # next but one: 1/6; zero beyond), which least squares on independent residuals ignores: the
    # variance of a parameter fitted over many lines is 1 + 2 (2/3 + 1/6) = 8/3 times larger
    inflation = HANN_LINE_INFLATION if any(k is not None for k in data.kernels) else 1.0
    std = res.std * np.sqrt(inflation)
    for s, v, sd in zip(specs, res.x, std):
        params[s.name] = (Parameter.make(s.name, v, sd, ribs=ribs) if s.per_rib
                          else Parameter.make(s.name, v, sd, unit=s.unit))
    for k, v in fixed.items():
        params.setdefault(k, Parameter.make(k, v, 0.0, unit=units.unit_of(k)))
    sd = np.where(res.std > 0, res.std, np.nan)
    corr = res.cov / np.outer(sd, sd)          # unchanged by the common inflation

    keys = {"tension_N": [], "sensor": [], "frequency_Hz": []}
    mag_m, mag_f, ph_m, ph_f, groups, series = [], [], [], [], [], {}
    for k, (fr, Hf) in enumerate(zip(data.frfs, model_H)):
        n = len(fr.H)
        keys["tension_N"].append(np.full(n, float(fr.tension_N)))
        keys["sensor"].append(np.full(n, str(fr.sensor), dtype=object))
        keys["frequency_Hz"].append(fr.frequency_Hz)
        mdb, fdb = DB * np.log(np.abs(fr.H)), DB * np.log(np.abs(Hf))
        pm = np.degrees(np.angle(fr.H))
        dph = np.degrees(np.angle(fr.H / Hf))
        mag_m.append(mdb), mag_f.append(fdb), ph_m.append(pm), ph_f.append(pm - dph)
        rms_db = float(np.sqrt(np.mean((mdb - fdb) ** 2)))
        groups.append({"name": fr.label, "tension_N": float(fr.tension_N), "sensor": str(fr.sensor),
                       "n_lines": int(n), "rms_dB": rms_db,
                       "rms_phase_deg": float(np.sqrt(np.mean(dph ** 2))), "parameters": {}})
        series[f"frf_{k + 1}"] = {"frequency_Hz": fr.frequency_Hz, "H_measured": fr.H,
                                  "H_model": Hf, "_units": {"frequency_Hz": "Hz",
                                                            "H_measured": "m/N", "H_model": "m/N"}}
    keys = {k: np.concatenate(v) for k, v in keys.items()}
    t_mag = Table("magnitude", keys, np.concatenate(mag_m), np.concatenate(mag_f), "dB",
                  "magnitude_dB")
    t_ph = Table("phase", dict(keys), np.concatenate(ph_m), np.concatenate(ph_f), "deg",
                 "phase_deg")
    warnings = list(data.ctx_warnings)
    at_bound = [n for n, b in zip(names, res.at_bound) if b]
    if at_bound:
        warnings.append("parameter(s) ended on a bound: " + ", ".join(at_bound))
    warnings += EffectSet(list(effects), values, data.ctx).warnings()
    if starts.get("note"):
        warnings.append(starts["note"])
    disc = None
    if drive is None and ok and names:
        # the mesh must not pose as physics: the optimum on twice the span's elements
        fine = model_frfs(data, values, effects, 2 * n_elements)
        delta = log_residual(data, model_H) - log_residual(data, fine)
        disc = discretisation.parameter_shift(res.jac, res.weights, delta, names, std,
                                              elements=n_elements, finer=2 * n_elements)
        w_disc = discretisation.warning(disc)
        if w_disc:
            warnings.append(w_disc)
    extra_model = {"model": "FE span", "elements": int(n_elements)}
    if drive is not None:
        from beltid.models.drive_frf import EI_STEP

        extra_model = {"model": "linearised ANCF drive", "elements": drive.n_elements,
                       "statics": drive.n_statics, "statics_s": round(drive.statics_s, 3),
                       "evaluations": drive.n_evaluations, "EI_step_relative": EI_STEP,
                       "jobs": drive.executor.jobs}
    return FitResult(
        command=command, model=model, effects=list(effects), parameters=params,
        tables={"magnitude": t_mag, "phase": t_ph}, groups=groups, series=series,
        success=ok,
        message=msg if not ok else (f"least squares on log H over {data.n_lines} lines of "
                                    f"{len(data.frfs)} FRF(s) at {len(data.groups)} tension(s)"),
        warnings=warnings,
        extra={"fit": {"chi2": res.chi2, "dof": res.dof, "aicc": res.aic(), "bic": res.bic(),
                       "nfev": res.nfev, "n_free": len(specs), "at_bound": at_bound,
                       "residual": "complex log of H, coherence-weighted",
                       "welch_window_smoothing": bool(inflation > 1.0),
                       "line_correlation_variance_factor": inflation, **extra_model},
               "correlation": {"names": names, "matrix": np.round(corr, 6).tolist()},
               "frf_rms_dB": [{"tension_N": g["tension_N"], "sensor": g["sensor"],
                               "rms_dB": g["rms_dB"]} for g in groups],
               "start": {k: v for k, v in starts.items() if k != "circle_fit"},
               "circle_fit_starts": starts.get("circle_fit", []),
               "excitation_m": data.excitation_m, "fixed": dict(fixed),
               "lines_used": data.excluded,
               "effects_given": effects,
               "noise": {"sigma": {"magnitude": noise_estimate(data)},
                         "source": "second differences of ln|H| along frequency"},
               **({"discretisation": disc} if disc else {})},
        input_files=_provenance(data))


def _provenance(data) -> list:
    out = {}
    for fr in data.frfs:
        if fr.provenance:
            out.setdefault(str(fr.provenance.get("path", fr.source)), fr.provenance)
    return list(out.values())


__all__ = ["FRFSet", "fit_frf", "drive_model", "frf_lines", "model_frfs", "log_residual",
           "start_values", "noise_estimate", "MODELS"]
