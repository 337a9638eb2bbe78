"""Bending stiffness EI from span natural frequencies (MODEL.md §4.2).

EI (N m^2/rib) and the parameters of the enabled effects are fitted by weighted least squares to
every (tension, mode[, sensor]) point of a frequencies table, with the model's frequencies from

- ``string``: f_i = i/(2 L_sp) sqrt(F/rho) (no EI unless the ``bending-stiffness`` effect is on),
- ``span``:   equation (11), or the tensioned-beam FE when end springs or point masses are on,
- ``drive``:  the upper-span frequencies of the two-pulley ANCF belt drive
  (:mod:`beltid.models.drive`), which includes the belt's wrap on the pulleys.

Uncertainties: 1-sigma from the Jacobian (see :mod:`beltid.identify.lsq`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from beltid import units
from beltid.effects import EFFECTS
from beltid.effects.added_mass import point_masses
from beltid.effects.tension_offset import effective_tension
from beltid.errors import InputError
from beltid.identify import lsq
from beltid.identify.result import FitResult, Parameter, Table
from beltid.models import span as span_model
from beltid.models import string as string_model

MODELS = ("string", "span", "drive")


@dataclass
class ParamSpec:
    name: str
    start: float
    lower: float
    upper: float
    unit: str
    per_rib: bool = False


def rig_geometry(cfg) -> dict:
    """Span geometry from a config: span length (m) = the pulleys' centre distance (equal pulleys,
    so the free span runs between the tangent points), rho (kg/m, whole belt), ribs."""
    return {"span_m": float(cfg["rig"]["center_distance_m"]),
            "rho": float(cfg["belt"]["mass_per_length_kg_m"]),
            "ribs": int(cfg["belt"]["ribs"]),
            "excitation_m": float(cfg["rig"]["excitation_position_m"])}


def parameter_specs(model: str, effects: dict, cfg) -> tuple[list[ParamSpec], dict]:
    """Free parameters (with start values and bounds) and fixed values for a frequency fit."""
    if model not in MODELS:
        raise InputError(f"unknown model '{model}' for fit-ei (known: {', '.join(MODELS)})",
                         column="--model")
    EI0 = float(cfg["belt"]["EI_Nm2_per_rib"])
    specs, fixed = [], {}
    if model in ("span", "drive"):
        specs.append(ParamSpec("EI", EI0, 0.0, 10.0, units.unit_of("EI"), True))
    for name, given in effects.items():
        if name in ("hysteretic-damping", "clamp-compliance"):
            raise InputError(f"effect '{name}' does not change span natural frequencies; use it "
                             "with a damping or longitudinal fit", column="--effect")
        eff = EFFECTS[name]
        # of an exclusive group (dF_N | scale) one member is fitted: the first one not fixed,
        # and only if no other member of the group is fixed (dF_N = 0 fixed -> scale fitted)
        open_ex = [q for q in eff.exclusive if q not in given]
        fit_ex = open_ex[0] if open_ex else None
        for p in eff.params:
            full = "EI" if name == "bending-stiffness" else f"{name}.{p.name}"
            if p.name in given:
                fixed[full] = float(given[p.name])
            elif name == "added-mass" and p.name == "position_m":
                fixed[full] = float(cfg["rig"]["excitation_position_m"])  # MODEL.md §5 default
            elif p.name in eff.exclusive and p.name != fit_ex:
                continue
            else:
                start = EI0 if full == "EI" else p.start
                specs.append(ParamSpec(full, start, p.lower, p.upper, p.unit, full == "EI"))
    return specs, fixed


def make_predictor(model: str, cfg, fixed: dict, drive_solver=None):
    """A function (values: dict, tension_N, mode) -> frequencies in Hz for ``model``.

    ``values`` holds per-rib EI and effect parameters by their JSON names (fixed ones merged in).
    """
    g = rig_geometry(cfg)

    def predict(values, F, mode):
        v = {**fixed, **values}
        Feff = effective_tension(F, v.get("tension-offset.dF_N", 0.0), v.get("tension-offset.scale", 1.0))
        if np.any(Feff <= 0):
            return np.full(np.shape(F), np.nan)
        EI = units.to_whole_belt(v["EI"], g["ribs"]) if "EI" in v else None
        k = v.get("end-restraint.k_theta_Nm_per_rad", 0.0)
        masses = point_masses(v, g["excitation_m"])
        if model == "string" and EI is None:
            return string_model.frequencies(Feff, mode, g["span_m"], g["rho"])
        if model in ("string", "span"):
            if k or masses:
                return span_model.frequencies_fe(Feff, mode, g["span_m"], g["rho"], EI, k_theta=k,
                                                 masses=masses)
            return span_model.frequencies_eq11(Feff, mode, g["span_m"], g["rho"], EI)
        if drive_solver is None:
            raise InputError("the drive model needs the ANCF simulator", column="--model")
        return drive_solver(Feff, mode, EI, masses)

    return predict


def fit_ei(table, model: str, cfg, effects: dict | None = None, *, drive_solver=None,
           command="fit-ei") -> FitResult:
    """Least-squares fit of EI (and enabled effects' parameters) to a :class:`FrequencyTable`."""
    effects = dict(effects or {})
    specs, fixed = parameter_specs(model, effects, cfg)
    predict = make_predictor(model, cfg, fixed, drive_solver)
    F, mode, f = table.tension_N, table.mode, table.frequency_Hz
    names = [s.name for s in specs]
    ribs = rig_geometry(cfg)["ribs"]

    def pred_x(x):
        return predict(dict(zip(names, x)), F, mode)

    if specs:
        res = lsq.fit(pred_x, [s.start for s in specs], f, names=names,
                      sigma=table.uncertainty_Hz, lower=[s.lower for s in specs],
                      upper=[s.upper for s in specs],
                      x_scale=[abs(s.start) if s.start else 1.0 for s in specs])
        model_f, ok, msg = res.model, res.success, res.message
        if not np.all(np.isfinite(model_f)):
            ok, msg = False, "model frequencies became undefined (non-positive effective tension)"
        params = {}
        for s, v, sd in zip(specs, res.x, res.std):
            params[s.name] = (Parameter.make(s.name, v, sd, ribs=ribs) if s.per_rib
                              else Parameter.make(s.name, v, sd, unit=s.unit))
        extra_fit = {"chi2": res.chi2, "dof": res.dof, "aicc": res.aic(), "bic": res.bic(),
                     "gradient": res.grad.tolist(), "nfev": res.nfev,
                     "at_bound": [n for n, b in zip(names, res.at_bound) if b]}
    else:
        model_f = pred_x([])
        ok, msg, params = True, "no free parameters: model evaluated as given", {}
        r = f - model_f
        n = len(f)
        rss = float(r @ r)
        extra_fit = {"chi2": rss, "dof": n, "aicc": n * np.log(rss / n) + 2 + 4 / max(n - 2, 1),
                     "bic": n * np.log(rss / n) + np.log(n)}
    for k, v in fixed.items():
        params.setdefault(k, Parameter.make(k, v, 0.0, ribs=ribs) if k == "EI"
                          else Parameter.make(k, v, 0.0, unit=units.unit_of(k)))
    keys = {"tension_N": F, "mode": mode}
    if table.sensor is not None:
        keys["sensor"] = np.asarray(table.sensor, dtype=object)
    t = Table("frequency", keys, f, model_f, "Hz", "frequency_Hz")
    from beltid.identify.diagnose import residual_structure

    warnings = []
    if specs and extra_fit["at_bound"]:
        warnings.append("parameter(s) ended on a bound: " + ", ".join(extra_fit["at_bound"]))
    return FitResult(command=command, model=model, effects=list(effects), parameters=params,
                     tables={"frequency": t}, success=ok,
                     message=msg if not ok else f"least squares over {len(f)} (tension, mode) points",
                     warnings=warnings,
                     extra={"fit": extra_fit, "fixed": dict(fixed),
                            "residual_structure": residual_structure(t)},
                     input_files=[table.provenance] if table.provenance else [])
