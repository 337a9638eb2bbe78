"""Global refits: least squares started from the baseline's optimum *and* from starts spread
over the plausible range of every added parameter, keeping the best (docs/model.md §5).

Why: the misfit of an effect's parameters is not convex. A point mass acts on mode k through
sin^2(k pi x/L), so the misfit over its position has a minimum near every node and antinode
(measured: a 7.6 g mass at 0.48 L was fitted at 0.08 m, RMS 8 Hz against a noise of 0.02 Hz); an
end spring's effect saturates, so from a start of 1 N m/rad a fit fell to 4e-5 N m/rad, the
baseline. One local fit from one start finds whichever minimum is nearest.

How, per fit with added parameters:

1. *Starts.* The baseline's optimum with the added parameters neutral (the model the fit
   contains: a nested fit from there cannot end above the baseline), the configured starts, and
   a grid over each added parameter (:func:`scan_values`): a decade grid up to the plausible
   maximum for stiffness- and mass-like parameters ("log"), both signs and zero for offsets
   ("signed-log"), a linear grid for factors ("linear"), and a scan along the span for a
   position ("position"; over the half span when the model is mirror-symmetric, whose mirror
   image gives the same frequencies). Several added parameters: the product of their grids,
   thinned at random (a fixed seed: the same table gives the same fit) to ``SCREEN_BUDGET``.
2. *Screening.* Every grid start is evaluated once, the baseline's parameters at the baseline's
   optimum; the ``POLISH`` best are kept.
3. *Polish.* A local fit from each kept start, the baseline start and the configured one; the
   smallest chi^2 among the successful ones wins (the search is reported: starts screened, local
   fits, which start won, the chi^2 of each).
"""

from __future__ import annotations

import numpy as np

#: Most grid starts screened per fit.
SCREEN_BUDGET = 80
#: Grid starts polished by a local fit (besides the baseline's and the configured start).
POLISH = 3
#: Points of a "position" scan: fractions of the span (of the half span if mirror-symmetric).
POSITION_FRACTIONS = np.linspace(0.1, 1.0, 10)


def scan_values(kind, plausible, lower, upper, neutral=0.0, span_m=None, mirror=True):
    """Grid values of one parameter over its plausible range (module docstring, step 1), inside
    [lower, upper]; none (empty) when the plausible range is not finite. ``kind`` None infers:
    a position scan is never inferred; a range from 0 (or above) is "log", a range round the
    neutral value 1 is "linear", a range across 0 "signed-log"."""
    lo, hi = (float(plausible[0]), float(plausible[1]))
    if kind != "position" and not (np.isfinite(lo) and np.isfinite(hi)):
        # no plausible range declared (a plugin's or discover's term): its configured start only
        return np.array([])
    lo, hi = max(lo, lower), min(hi, upper)
    if kind is None:
        if neutral == 1.0 and lo > 0:
            kind = "linear"
        elif lo >= 0:
            kind = "log"
        else:
            kind = "signed-log"
    if kind == "position":
        if not span_m:
            return np.array([])
        reach = 0.5 * span_m if mirror else span_m
        x = POSITION_FRACTIONS * reach
        # a point exactly at the middle or an end is where mode shapes have nodes: keep inside
        return np.clip(x - 0.02 * reach * (x >= reach), lower, upper)
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return np.array([])
    if kind == "linear":
        return np.linspace(lo, hi, 5)
    if kind == "log":
        top = hi
        bottom = max(lo, top * 1e-3) if lo > 0 else top * 1e-3
        return np.geomspace(bottom, top, 4)
    if kind == "signed-log":
        top = max(abs(lo), abs(hi))
        mags = np.geomspace(top * 1e-2, top, 3)
        vals = np.concatenate([-mags[::-1], [0.0], mags])
        return vals[(vals >= lo) & (vals <= hi)]
    raise ValueError(f"unknown scan kind {kind!r}")


def grid(scans: list, budget: int = SCREEN_BUDGET, seed: int = 0) -> np.ndarray:
    """The product of the parameters' grids ``scans`` (one array each), rows of start values,
    thinned to ``budget`` rows at random with a fixed seed (module docstring, step 1)."""
    if not scans or any(len(s) == 0 for s in scans):
        return np.empty((0, len(scans)))
    mesh = np.stack([m.ravel() for m in np.meshgrid(*scans, indexing="ij")], axis=1)
    if len(mesh) > budget:
        pick = np.random.default_rng(seed).choice(len(mesh), size=budget, replace=False)
        mesh = mesh[np.sort(pick)]
    return mesh


def best_of(local, starts: list, labels: list):
    """Run ``local(x0) -> LsqResult`` from each start and keep the smallest chi^2 among the
    successful fits (the smallest of all if none succeeded). Returns (result, report)."""
    results, seen = [], []
    for x0, lab in zip(starts, labels):
        x0 = np.asarray(x0, dtype=float)
        if any(np.allclose(x0, s, rtol=1e-9, atol=0.0) for s in seen):
            continue
        seen.append(x0)
        results.append((local(x0), lab))
    ok = [r for r in results if r[0].success and np.isfinite(r[0].chi2)]
    pool = ok or [r for r in results if np.isfinite(r[0].chi2)] or results
    best, lab = min(pool, key=lambda r: r[0].chi2 if np.isfinite(r[0].chi2) else np.inf)
    report = {"local_fits": len(results), "best_start": lab,
              "chi2": {f"{i}:{lb}": float(r.chi2) for i, (r, lb) in enumerate(results)},
              "successful": len(ok)}
    return best, report


def global_fit(local, specs, x_start, chi2, span_m=None, mirror=False, coarse=None,
               polish=None):
    """The global refit of the module docstring. ``local(x0, free=None) -> LsqResult`` fits from
    x0 (``free``: a mask of the parameters fitted, the others held at x0); ``specs`` the free
    parameters in order, each with ``name, lower, upper, neutral, plausible, scan`` and ``effect``
    (True: added by an effect; False: the model's own, e.g. EI); ``x_start`` their configured
    starts; ``chi2(x)`` the fit's weighted misfit; ``span_m`` and ``mirror`` for a position scan.
    ``coarse``: (local, chi2) of a cheaper model of the same parameters (a coarser mesh), on
    which the starts are screened and polished; the winner is then polished with ``local``.
    Returns (LsqResult, search report: starts screened, local fits, the winning start, chi^2 of
    each, the baseline's chi^2). ``polish``: grid starts polished (default POLISH; a cheap model
    affords more)."""
    added = np.array([bool(getattr(s, "effect", True)) for s in specs])
    lower = np.array([s.lower for s in specs])
    upper = np.array([s.upper for s in specs])

    neutral = np.where(added, np.clip([s.neutral for s in specs], lower, upper), x_start)
    x_base = neutral.copy()
    if (~added).any():
        x_base[~added] = local(neutral, free=~added).x
    starts, labels = [x_start], ["configured"]
    # a model parameter the baseline put on a bound (EI = 0) also starts inside, at its
    # configured value (docs/model.md §5)
    on_bound = (~added) & ((np.abs(x_base - lower) <= 1e-9 * np.maximum(upper - lower, 1.0))
                           | (np.abs(upper - x_base) <= 1e-9 * np.maximum(upper - lower, 1.0)))
    scans = [scan_values(s.scan, s.plausible, s.lower, s.upper, s.neutral, span_m, mirror)
             for s, a in zip(specs, added) if a]
    G = grid(scans)
    for base_x, what in ((x_base, "grid"), (np.where(on_bound, x_start, x_base),
                                            "grid, bounded parameters at their configured start")):
        if what != "grid" and not on_bound.any():
            continue
        for row in G:
            x = base_x.copy()
            x[added] = row
            starts.append(x)
            labels.append(what + " " + ", ".join(f"{s.name}={v:.4g}"
                                                 for s, v, a in zip(specs, x, added) if a))
    local_s, chi2_s = coarse if coarse is not None else (local, chi2)
    cost = np.array([chi2_s(x) for x in starts])
    order = [i for i in np.argsort(cost, kind="stable") if np.isfinite(cost[i])][:polish or POLISH]
    # no start where the model is defined (a tension offset making every span force negative):
    # the configured start's own fit says why (lsq's bad-start InputError), instead of min() of
    # nothing (exit 1, found by tests/test_property_config.py)
    order = order or [0]
    res, report = best_of(local_s, [starts[i] for i in order], [labels[i] for i in order])
    if coarse is not None:
        # the winner of the search, polished on the fit's own model
        res = local(res.x)
        report["polished_on_the_fit_model"] = True
    base_chi2 = chi2(x_base)
    if not (res.success and res.chi2 <= base_chi2 * (1 + 1e-9)):
        # the nested model's own optimum: a refit must never end above the baseline it contains
        again, rep = best_of(local, [x_base], ["baseline"])
        if (again.success and not res.success) or again.chi2 < res.chi2:
            res = again
            report["best_start"] = "baseline"
        report["local_fits"] += 1
        report["chi2"].update({f"{len(report['chi2'])}:baseline": float(again.chi2)})
    report.update(screened=len(starts), baseline_chi2=base_chi2, mirror_symmetric=mirror)
    return res, report


__all__ = ["SCREEN_BUDGET", "POLISH", "scan_values", "grid", "best_of", "global_fit"]
