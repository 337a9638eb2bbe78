"""Discretisation that cannot pose as physics: how much a fit's parameters would move on a twice
finer mesh (docs/model.md §5, 'Discretisation').

At the optimum x of a weighted least-squares fit, the model on the finer mesh differs from the
fitted one by delta (one extra solve per tension). To first order the optimum of the finer model
moves by

    dx = pinv(J_r) (w delta),      J_r = d r_w / dx, r_w = w (data - model)

(minimise |w (data - model - delta) - ... |^2 about x, where J_r^T r_w = 0). A parameter whose
shift exceeds its 1-sigma is then set by the mesh as much as by the data: the fit warns, and a
diagnosis that finds an effect there may be finding the mesh.
"""

from __future__ import annotations

import numpy as np


def parameter_shift(jac_r, weights, delta, names, std, *, elements, finer, units=None) -> dict:
    """The ``discretisation`` object of a fit: the first-order parameter change (module
    docstring) when the model moves by ``delta`` (model units, at the data points) from the
    mesh of ``elements`` to that of ``finer``; ``jac_r`` d r_w/dx at the optimum, ``weights`` the
    residual weights, ``std`` the parameters' 1-sigma (in the fit's units, as ``jac_r``).
    {"elements", "finer", "max_model_change", "parameters": {name: {"change", "change_sigma"}},
    "converged": every |change| <= 1-sigma}."""
    delta = np.asarray(delta, dtype=float)
    J = np.asarray(jac_r, dtype=float)
    w = np.asarray(weights, dtype=float)
    ok = np.isfinite(delta)
    dx = np.zeros(J.shape[1])
    if ok.any() and J.size:
        dx = np.linalg.lstsq(J[ok], w[ok] * delta[ok], rcond=None)[0]
    params = {}
    for nm, d, s in zip(names, dx, std):
        z = abs(d) / s if (np.isfinite(s) and s > 0) else (0.0 if d == 0 else np.inf)
        params[nm] = {"change": float(d), "change_sigma": float(z),
                      **({"unit": units[nm]} if units and nm in units else {})}
    worst = max((p["change_sigma"] for p in params.values()), default=0.0)
    return {"elements": int(elements), "finer": int(finer),
            "max_model_change": float(np.max(np.abs(delta[ok]))) if ok.any() else None,
            "parameters": params, "worst_change_sigma": float(worst),
            "converged": bool(worst <= 1.0)}


def warning(disc: dict, what: str = "") -> str | None:
    """The fit's warning when the mesh moves a parameter by more than its 1-sigma, else None."""
    if disc is None or disc.get("converged", True):
        return None
    bad = [f"{n} by {p['change']:.3g} ({p['change_sigma']:.1f} sigma)"
           for n, p in disc["parameters"].items() if p["change_sigma"] > 1.0]
    return (f"discretisation: on a mesh of {disc['finer']} elements instead of "
            f"{disc['elements']}{what} the optimum moves " + ", ".join(bad) + ": the mesh, not "
            "only the data, sets these values; refine it (--elements) before reading them")


__all__ = ["parameter_shift", "warning"]
