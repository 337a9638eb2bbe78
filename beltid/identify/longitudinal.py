"""Longitudinal stiffness EA and Kelvin–Voigt damping cA from belt–weight specimens (docs/model.md §4.1).

Per specimen, equation (10) turns the natural frequency omega0 and damping ratio delta (from a
decay fit or a modal table) into EA = omega0^2 m L and cA = 2 delta m L omega0 (whole belt).
Jointly, one EA and one cA (and the parameters of enabled effects, which change the vibrating
length L_i -> L_e,i, e.g. L_i + dL at compliant clamps) are fitted by weighted least squares to
every specimen's frequency and damping ratio:

    f_i = sqrt(EA / (m_i L_e,i)) / (2 pi),   delta_i = cA / (2 sqrt(EA m_i L_e,i))

Weights are the specimens' own 1-sigma uncertainties where known (decay fits); otherwise each
residual group (frequency, damping) gets one sigma estimated from its own residuals (with the
degrees of freedom left after the parameters it determines). When the scatter exceeds the stated
uncertainties the covariance is inflated by the group's reduced chi-square (Birge ratio), so that
the reported 1-sigma of EA and cA covers the spread between specimens.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from beltid import units
from beltid.effects import EFFECTS, EffectSet, effect_parameters
from beltid.signal.decay import DecayFit
from beltid.identify.lsq import aicc
from beltid.result import FitResult, Parameter, Table
from beltid.models import belt_weight as bw

TWO_PI = 2 * np.pi


@dataclass
class SpecimenObs:
    """One specimen's observed modal parameters (omega0 rad/s, delta 1) and metadata (SI)."""

    name: str
    length_m: float
    mass_kg: float
    omega0: float
    delta: float
    omega0_std: float = np.nan
    delta_std: float = np.nan
    cov: float = 0.0
    decay: DecayFit | None = None


def _per_specimen(s: SpecimenObs, ribs: int) -> dict:
    EA, EA_s, cA, cA_s = bw.ea_ca_from_modal(s.omega0, s.delta, s.mass_kg, s.length_m,
                                              s.omega0_std,
                                              s.delta_std, s.cov)
    g = {"specimen": s.name, "length_m": s.length_m, "mass_kg": s.mass_kg,
         "frequency_Hz": s.omega0 / TWO_PI, "damping_ratio": s.delta,
         "parameters": {"EA": Parameter.make("EA", EA, EA_s, ribs, whole_belt=True),
                        "cA": Parameter.make("cA", cA, cA_s, ribs, whole_belt=True)}}
    if np.isfinite(s.omega0_std):
        g["frequency_std_Hz"] = s.omega0_std / TWO_PI
        g["damping_ratio_std"] = s.delta_std
    if s.decay is not None:
        g["logdec_damping_ratio"] = s.decay.logdec_delta
        g["hilbert_damping_ratio"] = s.decay.hilbert_delta
        g["snr_dB"] = s.decay.snr_dB
    return g


def fit_longitudinal(specimens: list[SpecimenObs], ribs: int, effects: dict | None = None,
                     *, input_files=(), config_text="", advise=True) -> FitResult:
    """Joint least-squares EA, cA (per rib and whole belt, with 1-sigma) over all specimens.

    ``effects`` maps enabled effect names to given parameter values ({} = fitted); the effects
    of the belt-weight model act through their ``effective_length`` hook (beltid/effects). Returns a :class:`FitResult` whose main table is
    the frequency residual (Hz), with a second table for the damping ratio.
    """
    effects = dict(effects or {})
    n = len(specimens)
    L = np.array([s.length_m for s in specimens])
    m = np.array([s.mass_kg for s in specimens])
    f_meas = np.array([s.omega0 for s in specimens]) / TWO_PI
    z_meas = np.array([s.delta for s in specimens])
    f_std = np.array([s.omega0_std for s in specimens]) / TWO_PI
    z_std = np.array([s.delta_std for s in specimens])
    groups = [_per_specimen(s, ribs) for s in specimens]
    warnings = []

    # the enabled effects' parameters (beltid/effects): all act on the vibrating length
    ctx = {"model": "belt-weight", "lengths_m": L.tolist()}
    eff_specs, eff_fixed = effect_parameters(effects, ctx, "longitudinal")
    eff_names = [q.name for q in eff_specs]
    es_names = list(effects)

    # start values: per-specimen averages of equation (10)
    EA0 = float(np.mean([g["parameters"]["EA"].whole_belt for g in groups]))
    cA0 = float(np.mean([g["parameters"]["cA"].whole_belt for g in groups]))
    x0 = [EA0, cA0] + [q.start for q in eff_specs]
    p_f = 1 + len(eff_specs)  # parameters the frequencies determine
    dof_f, dof_z = n - p_f, n - 1
    if eff_specs and n < 2 + len(eff_specs):
        warnings.append(f"{', '.join(eff_names)} with {n} specimen(s): EA and the effect's "
                        "parameters are not all determined with any redundancy")

    def length_of(x):
        vals = {**eff_fixed, **dict(zip(eff_names, x[2:]))}
        return EffectSet(es_names, vals, ctx).effective_length(L)

    def predict(x):
        EA, cA = x[0], x[1]
        Le = length_of(x)
        return bw.natural_frequency(EA, m, Le) / TWO_PI, bw.damping_ratio(EA, cA, m, Le)

    known_f, known_z = np.all(np.isfinite(f_std) & (f_std > 0)), np.all(np.isfinite(z_std) & (z_std > 0))
    sf = f_std if known_f else np.full(n, max(1e-3 * f_meas.mean(), 1e-12))
    sz = z_std if known_z else np.full(n, max(1e-2 * z_meas.mean(), 1e-9))

    lower = [0.0, 0.0] + [q.lower for q in eff_specs]
    upper = [np.inf, np.inf] + [q.upper for q in eff_specs]
    x_scale = [EA0, max(cA0, 1e-9)] + [q.typical for q in eff_specs]

    def solve(x_start, wf, wz):
        def fun(x):
            fm, zm = predict(x)
            return np.concatenate([(f_meas - fm) / wf, (z_meas - zm) / wz])
        return optimize.least_squares(fun, x_start, bounds=(lower, upper), x_scale=x_scale,
                                      xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)

    res = solve(x0, sf, sz)
    # second pass: unknown sigmas from the group residuals, then Birge-ratio inflation
    fm, zm = predict(res.x)
    rf, rz = f_meas - fm, z_meas - zm
    std_ok = True
    if not known_f:
        if dof_f > 0:
            sf = np.full(n, max(np.sqrt(rf @ rf / dof_f), 1e-6 * f_meas.mean()))
        else:
            std_ok = False
    if not known_z:
        if dof_z > 0:
            sz = np.full(n, max(np.sqrt(rz @ rz / dof_z), 1e-6 * max(z_meas.mean(), 1e-6)))
        else:
            std_ok = False
    chi_f = float(np.sum((rf / sf) ** 2) / dof_f) if dof_f > 0 else np.nan
    chi_z = float(np.sum((rz / sz) ** 2) / dof_z) if dof_z > 0 else np.nan
    sf = sf * np.sqrt(max(1.0, np.nan_to_num(chi_f, nan=1.0)))
    sz = sz * np.sqrt(max(1.0, np.nan_to_num(chi_z, nan=1.0)))
    res = solve(res.x, sf, sz)
    J = res.jac
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((len(x0), len(x0)), np.nan)
    if not std_ok:
        cov[:] = np.nan
        warnings.append("too few specimens to estimate the scatter of the data and no measurement "
                        "uncertainties were given: the joint parameters have no uncertainty")
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    EA, cA = res.x[0], res.x[1]
    params = {"EA": Parameter.make("EA", EA, std[0], ribs, whole_belt=True),
              "cA": Parameter.make("cA", cA, std[1], ribs, whole_belt=True)}
    for j, q in enumerate(eff_specs):
        params[q.name] = Parameter.make(q.name, res.x[2 + j], std[2 + j], unit=q.unit)
    for k, v in eff_fixed.items():
        params[k] = Parameter.make(k, v, 0.0, unit=units.unit_of(k))
    fm, zm = predict(res.x)
    keys = {"specimen": np.array([s.name for s in specimens], dtype=object),
            "length_m": L, "mass_kg": m}
    tables = {"frequency": Table("frequency", keys, f_meas, fm, "Hz", "frequency_Hz"),
              "damping_ratio": Table("damping_ratio", keys, z_meas, zm, "1", "damping_ratio")}

    ea = np.array([g["parameters"]["EA"].value for g in groups])
    ca = np.array([g["parameters"]["cA"].value for g in groups])
    spread = {name: {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if n > 1 else 0.0,
                     "min": float(v.min()), "max": float(v.max()),
                     "relative_range": float(np.ptp(v) / v.mean()) if v.mean() else np.nan,
                     "unit": units.unit_of(name)}
              for name, v in (("EA", ea), ("cA", ca))}
    diagnostics = {"spread": spread, "reduced_chi2": {"frequency": chi_f, "damping_ratio": chi_z}}
    trend = None
    if n >= 3 and np.ptp(L) > 0:
        slope, cov_s = np.polyfit(L, ea, 1, cov=True) if n > 3 else (np.polyfit(L, ea, 1), None)
        s_std = float(np.sqrt(cov_s[0, 0])) if cov_s is not None else np.nan
        diagnostics["EA_trend_with_length"] = {
            "slope_N_per_rib_per_m": float(slope[0]), "slope_std": s_std,
            "relative_change_per_0.1m": float(slope[0] * 0.1 / ea.mean())}
        length_effects = [nm for nm, e in EFFECTS.items()
                          if "belt-weight" in e.models and "length" in e.patterns]
        if not effects and length_effects and spread["EA"]["relative_range"] > 0.02 and advise:
            trend = (f"EA per specimen ranges over {spread['EA']['relative_range'] * 100:.1f} % "
                     f"and changes by {slope[0] * 0.1 / ea.mean() * 100:+.1f} % per 0.1 m of "
                     "specimen length: ")
    ok = bool(res.success)
    fit_info = _information(tables, len(x0))
    if trend is not None:
        warnings.append(trend + _length_advice(specimens, ribs, length_effects,
                                               fit_info["aicc"]))
    fit_info["n_free"] = len(x0)
    noise = {"sigma": None, "source": None}
    if known_f and known_z:
        noise = {"sigma": {"frequency": (f_std).tolist(), "damping_ratio": z_std.tolist()},
                 "source": "decay-fit uncertainties of each specimen"}
    return FitResult(
        command="fit-longitudinal", model="belt-weight", effects=list(effects), parameters=params,
        tables=tables, groups=groups, success=ok,
        message=("joint fit of EA and cA over %d specimen%s" % (n, "s" if n != 1 else "")) if ok
        else f"joint least squares did not converge: {res.message}",
        warnings=warnings, extra={"diagnostics": diagnostics, "ribs": ribs, "fit": fit_info,
                                  "effects_given": effects, "noise": noise},
        input_files=list(input_files), config_text=config_text,
        series=_series(specimens),
    )


def _length_advice(specimens, ribs, names, base_aicc) -> str:
    """The advice after a trend of EA with specimen length: the length effects whose refit is
    clearly better *and* determines its values (what the diagnosis would accept), or, when none
    does, that the data do not tell (advice the diagnosis would reject is not given)."""
    from beltid.identify.diagnose import CLEARLY_BETTER

    good, weak = [], []
    for nm in names:
        r = fit_longitudinal(specimens, ribs, {nm: {}}, advise=False)
        d = r.extra["fit"]["aicc"] - base_aicc
        new = {k: p for k, p in r.parameters.items() if k.startswith(nm + ".")}
        vals = ", ".join(f"{k.split('.', 1)[1]} = {p.value:.3g} ± {p.std:.2g} {p.unit}"
                         for k, p in new.items())
        determined = all(np.isfinite(p.std) and p.std < abs(p.value) for p in new.values())
        if r.success and d < CLEARLY_BETTER and determined:
            good.append(f"--effect {nm} (a refit with it: dAICc {d:.1f}, {vals})")
        else:
            weak.append(f"{nm}: {vals}" + ("" if determined else ", not determined"))
    if good:
        return "an effect at the clamps is likely; try " + " or ".join(good)
    return ("an effect at the clamps would make this pattern, but these data do not determine "
            "one (" + "; ".join(weak) + "): more specimen lengths, or decay records with their "
            "uncertainties, would tell")


def _series(specimens) -> dict:
    out = {}
    for i, s in enumerate(specimens):
        if s.decay is not None:
            d = s.decay
            out[f"decay_{i:02d}"] = {"time_s": d.t, "signal": d.y, "fit": d.fitted,
                                     "envelope": d.envelope,
                                     "_units": {"time_s": "s"}, "_name": s.name}
    return out


def _information(tables, n_params) -> dict:
    """Information criteria for Gaussian errors with one unknown variance per residual group:
    -2 ln L = sum_g n_g ln(RSS_g / n_g), k = parameters + one variance per group; AICc where
    n - k - 1 > 0, else the uncorrected AIC (flagged), so few specimens still rank honestly."""
    n = sum(len(t.measured) for t in tables.values())
    k = n_params + len(tables)
    m2lnL = sum(len(t.measured) * np.log(max(float(t.residual @ t.residual), 1e-300) / len(t.measured))
                for t in tables.values())
    if n - k - 1 > 0:
        return {"aicc": aicc(m2lnL, n, k), "criterion": "AICc", "n": n, "k": k}
    return {"aicc": float(m2lnL + 2 * k), "criterion": "AIC (too few points for the AICc correction)",
            "n": n, "k": k}
