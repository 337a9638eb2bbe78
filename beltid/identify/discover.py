"""Beyond the catalogue: which physical term is missing from a fit (docs/model.md §5, "Discover").

At a fit's optimum, the residuals are regressed on a library of one-parameter perturbations of the
model's own equations (:mod:`beltid.effects.terms`), each entering through its first-order
sensitivity, selected sparsely and conservatively, and the selected terms are then refitted
exactly together with the baseline's parameters.

1. **Sensitivities** (docs/model.md (13)). One eigen-solve of the span FE per tension at the
   optimum gives the modes phi_k (mass-normalised) and omega_k^2; a term of parameter theta
   that adds dK theta and dM theta to the matrices moves them by
   d omega_k^2/d theta = phi_k^T (dK - omega_k^2 dM) phi_k, so d f_k/d theta = that/(8 pi^2 f_k).
   Every term costs quadratic forms, not solves. The baseline's own parameters enter by central
   differences of the fit's predictor (their directions are projected out of the library: what
   the baseline can absorb is not a discovery).
2. **Selection.** Forward steps on the weighted, baseline-projected residual e: the statistic of
   a step is the largest share of ||e||^2 one more term explains (one-sided for terms of one
   physical sign), and a term enters only when that beats the (1 - ALPHA) quantile of the same
   maximum over the whole library under pure noise (N_NULL draws of Gaussian noise through the
   same projections: the multiplicity of the library and the correlation of its columns are in
   the threshold). At most MAX_TERMS terms; then the best subset of that size by AICc (over all
   subsets: batched normal equations).
3. **Stability.** N_BOOT wild-bootstrap resamples (Rademacher signs on the residuals of the
   selected first-order model) repeat steps 2; a term's stability is the share of resamples that
   select it (the point-mass grid counts as one family). Only terms with stability >= STABLE
   are reported as selected.
4. **Exact refit.** The selected terms become transient effects (the registry's hooks, the same
   code an installed plugin runs) and the fit is repeated with them and the baseline's
   parameters free, from the first-order values. Its RMS, AICc and noise consistency
   (:func:`beltid.identify.diagnose.consistency`) give the verdict.

On pure-noise tables a term is selected in about ALPHA of the data sets
(tests/identify/test_discover.py measures it over many seeds).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from beltid import units
from beltid.effects import EFFECTS, Effect, EffectParam, EffectSet
from beltid.effects.terms import Term, frequency_library
from beltid.errors import InputError
from beltid.identify import lsq
from beltid.identify import span_ei

#: Level of the selection test (max over the library under pure noise).
ALPHA = 0.01
#: Draws of the pure-noise reference distribution.
N_NULL = 2000
#: Wild-bootstrap resamples of the stability selection.
N_BOOT = 200
#: Share of resamples a selected term needs.
STABLE = 0.6
#: Largest number of terms selected together.
MAX_TERMS = 3
#: Seed of the noise draws: the same fit gives the same discovery.
SEED = 20260522
#: A term whose column keeps less than this share of its norm after projecting out the
#: baseline's parameters cannot be told from them.
SEPARABLE = 1e-6
#: Runner-up subsets reported.
N_RUNNERS = 5

TWO_PI = 2.0 * np.pi


# ---- sensitivities ------------------------------------------------------------------------------

def _first_order_matrices(term: Term, beam, parts, EI, F, rho, k, masses, extra, ctx):
    """(dK, dM) per unit of the term's parameter at the model state (reduced dofs)."""
    n = parts["M0"].shape[0]
    zero = np.zeros((n, n))
    if term.hook == "matrices":
        got = term.function(parts, {term.param: 1.0}, ctx)   # the hooks are linear in theta
        return got.get("K", zero), got.get("M", zero)
    if term.hook == "effective_tension":
        h = 1e-3 * term.typical
        dF = float(term.function(F, {term.param: h}) - term.function(F, {term.param: -h})) / (2 * h)
        dFh = 1e-6 * max(F, 1.0)
        Kp, _ = beam.matrices(EI, F + dFh, rho, k, masses, extra)
        Km, _ = beam.matrices(EI, F - dFh, rho, k, masses, extra)
        return dF * (Kp - Km) / (2 * dFh), zero
    if term.hook == "end_springs":
        dK = zero.copy()
        i0, i1 = parts["ends"]
        dK[i0, i0] = dK[i1, i1] = 1.0
        return dK, zero
    if term.hook == "point_masses":
        N = beam.shape(term.position_m)
        return zero, np.outer(N, N)
    if term.hook == "effective_length":
        # the span stretched uniformly (nodes and point masses with it): matrices smooth in the
        # stretch, on the same degrees of freedom
        from beltid.models.beam_fe import SpanBeam

        eps = 1e-5
        out = []
        for s in (1 + eps, 1 - eps):
            b = SpanBeam(beam.L * s, beam.n, beam.nodes * s)
            out.append(b.matrices(EI, F, rho, k, [(m, x * s) for m, x in masses], extra))
        d = 2 * eps * beam.L
        return (out[0][0] - out[1][0]) / d, (out[0][1] - out[1][1]) / d
    raise ValueError(f"term {term.name}: no first-order form for hook {term.hook}")


def library_sensitivities(library, values, F, mode, *, ctx, effects, fixed, model):
    """d f/d theta (Hz per unit) of every library term at each (tension, mode) point, and the
    model's frequencies there (Hz): one eigen-solve of the span FE per tension."""
    from scipy import linalg

    from beltid.models import span as span_model

    v = {**fixed, **values}
    es = EffectSet(list(effects), v, ctx)
    Feff = es.effective_tension(F)
    Lsp = np.broadcast_to(es.effective_length(ctx["span_m"], Feff) if es.changes_length()
                          else np.float64(ctx["span_m"]), np.shape(F))
    EI = units.to_whole_belt(v["EI"], ctx["ribs"]) if "EI" in v else 0.0
    rho, k, masses = ctx["rho_kg_m"], es.end_springs(), es.point_masses()
    extra = es.matrices if es.has_matrices() else None
    nmax = int(np.max(mode))
    S = np.empty((len(F), len(library)))
    f_model = np.empty(len(F))
    for Fk, Lk in np.unique(np.stack([Feff, Lsp], axis=1), axis=0):
        sel = (Feff == Fk) & (Lsp == Lk)
        beam = span_model.beam(Lk, 24, [x for m, x in masses if m])
        K, M = beam.matrices(EI, Fk, rho, k, masses, extra)
        w2, V = linalg.eigh(K, M, subset_by_index=[0, nmax - 1])
        fk = np.sqrt(np.maximum(w2, 0.0)) / TWO_PI
        parts = beam.parts(EI, Fk, rho)
        idx = mode[sel] - 1
        f_model[sel] = fk[idx]
        for j, term in enumerate(library):
            dK, dM = _first_order_matrices(term, beam, parts, EI, Fk, rho, k, masses, extra, ctx)
            dw2 = np.einsum("ik,ij,jk->k", V, dK, V) - w2 * np.einsum("ik,ij,jk->k", V, dM, V)
            S[sel, j] = (dw2 / (2 * TWO_PI**2 * np.maximum(fk, 1e-300)))[idx]
    return S, f_model


def baseline_jacobian(predict, names, x0, typical, F, mode):
    """d f/d x of the fit's own parameters by central differences of its predictor (Hz/unit)."""
    J = np.empty((len(F), len(names)))
    for j, nm in enumerate(names):
        h = 1e-5 * max(abs(x0[j]), typical[j], 1e-30)
        xp, xm = dict(zip(names, x0)), dict(zip(names, x0))
        xp[nm] += h
        xm[nm] -= h
        J[:, j] = (predict(xp, F, mode) - predict(xm, F, mode)) / (2 * h)
    return J


# ---- selection ----------------------------------------------------------------------------------

def _basis(A, rel=1e-10):
    """Orthonormal basis of the columns of A."""
    if A.shape[1] == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U[:, s > rel * max(float(s.max()), 1e-300)] if s.size else U[:, :0]


class _Selector:
    """Forward selection with a pure-noise threshold, best subsets by AICc, on the weighted and
    baseline-projected residual ``e0`` and library columns ``C0`` (module docstring, 2.)."""

    def __init__(self, e0, C0, Q0, sign, n_params, rng):
        self.e0, self.C0, self.Q0 = e0, C0, Q0
        self.sign = np.asarray(sign, dtype=float)
        self.n, self.L = C0.shape
        self.p = n_params
        self.Z = rng.standard_normal((self.n, N_NULL))
        self.Z -= Q0 @ (Q0.T @ self.Z)                     # noise as the baseline leaves it
        self._crit = {}

    def _project(self, A, chosen):
        """A with the chosen library columns projected out, and that basis."""
        Q = _basis(self.C0[:, list(chosen)]) if chosen else np.zeros((self.n, 0))
        return A - Q @ (Q.T @ A), Q

    def _gains(self, C, nc, E):
        """Largest one-sided share of ||E||^2 (per column of E) one term explains, and which."""
        P = (C.T @ E) / nc[:, None]
        one = self.sign != 0
        P[one] = np.maximum(P[one] * self.sign[one, None], 0.0)
        G = P * P
        return G.max(axis=0) / np.maximum(np.sum(E * E, axis=0), 1e-300), G.argmax(axis=0)

    def _columns(self, chosen):
        C, Q = self._project(self.C0, chosen)
        nc = np.linalg.norm(C, axis=0)
        ok = nc > SEPARABLE * np.maximum(np.linalg.norm(self.C0, axis=0), 1e-300)
        ok[list(chosen)] = False
        C = np.where(ok, C, 0.0)
        return C, np.where(ok, nc, 1.0), Q

    def critical(self, chosen) -> float:
        key = frozenset(chosen)
        if key not in self._crit:
            C, nc, Q = self._columns(chosen)
            E = self.Z - Q @ (Q.T @ self.Z)
            t, _ = self._gains(C, nc, E)
            self._crit[key] = float(np.quantile(t, 1 - ALPHA))
        return self._crit[key]

    def forward(self, e):
        """[(term index, statistic, threshold)] of the forward steps that pass."""
        chosen, steps = [], []
        while len(chosen) < MAX_TERMS:
            C, nc, Q = self._columns(chosen)
            if not np.any(np.linalg.norm(C, axis=0) > 0):
                break
            ee = e - Q @ (Q.T @ e)
            t, j = self._gains(C, nc, ee[:, None])
            crit = self.critical(chosen)
            if not t[0] > crit:
                break
            chosen.append(int(j[0]))
            steps.append((int(j[0]), float(t[0]), crit))
        return steps

    def subsets(self, k):
        """All subsets of size k with their first-order coefficients and RSS (batched normal
        equations); coefficients of the wrong physical sign make a subset infeasible."""
        if k == 0:
            return np.zeros((1, 0), dtype=int), np.zeros((1, 0)), np.array([float(self.e0 @ self.e0)])
        idx = np.array(list(combinations(range(self.L), k)), dtype=int).reshape(-1, k)
        A = self.C0[:, idx]                                  # (n, s, k)
        G = np.einsum("nsi,nsj->sij", A, A)
        b = np.einsum("nsi,n->si", A, self.e0)
        good = np.abs(np.linalg.det(G)) > 1e-12 * np.prod(np.einsum("sii->si", G), axis=1)
        theta = np.full(b.shape, np.nan)
        theta[good] = np.linalg.solve(G[good], b[good][..., None])[..., 0]
        rss = float(self.e0 @ self.e0) - np.einsum("si,si->s", b, np.nan_to_num(theta))
        sg = self.sign[idx]
        feasible = good & np.all((sg == 0) | (sg * theta > 0), axis=1)
        rss = np.where(feasible, np.maximum(rss, 1e-300), np.nan)
        return idx, theta, rss

    def aicc(self, rss, k):
        return np.array([lsq.aicc(self.n * np.log(r / self.n), self.n, self.p + k + 1)
                         if np.isfinite(r) else np.inf for r in np.atleast_1d(rss)])


def _stability(sel: _Selector, chosen, theta, library, rng):
    """Share of wild-bootstrap resamples whose forward selection contains each chosen term (the
    point-mass grid as one family)."""
    fitted = sel.C0[:, chosen] @ theta if chosen else np.zeros(sel.n)
    res = sel.e0 - fitted
    fam = [t.name for t in library]
    hits = np.zeros(len(chosen))
    for _ in range(N_BOOT):
        e = fitted + res * rng.choice((-1.0, 1.0), size=sel.n)
        e -= sel.Q0 @ (sel.Q0.T @ e)
        got = {fam[j] if library[j].position_m is not None else j for j, *_ in sel.forward(e)}
        for i, j in enumerate(chosen):
            key = fam[j] if library[j].position_m is not None else j
            hits[i] += key in got
    return hits / N_BOOT


# ---- the exact refit ----------------------------------------------------------------------------

def term_effect(term: Term, name: str, value: float, span_m: float) -> Effect:
    """The term as an effect (its hook, its parameter starting at ``value``) for a refit."""
    big = 1e6 * max(abs(value), term.typical)
    lo = 0.0 if term.sign > 0 else -big
    if term.hook == "effective_tension" and term.unit == "1":
        lo = -0.9                                  # a span force must stay positive
    params = [EffectParam(term.param, float(value), lo, big, term.unit,
                          typical=max(abs(value), 1e-3 * term.typical))]
    for pname, unit, plo, phi in term.extra_params:
        params.append(EffectParam(pname, float(term.position_m), plo, phi, unit,
                                  typical=0.05 * span_m))
    return Effect(name, term.what, tuple(params), ("string", "span"), term.signature,
                  patterns=term.patterns, source="discover", **{term.hook: term.function})


def _effect_name(term: Term, taken) -> str:
    name = term.name
    while name in EFFECTS or name in taken:
        name += "-term"
    return name


# ---- readings -----------------------------------------------------------------------------------

def _g(x, d=3):
    return f"{x:.{d}g}"


def reading(term: Term, value, std, ctx, F) -> str:
    """The term's physical reading with its value (a sentence)."""
    v = f"{term.param} = {_g(value)} ± {_g(std, 2)} {term.unit}"
    Fmin, Fmax = float(np.min(F)), float(np.max(F))
    if term.name == "foundation":
        return f"{term.what}, {v} (k_f/rho = {_g(value / ctx['rho_kg_m'])} s^-2 added to omega^2)"
    if term.name == "EI-tension":
        if value != 0:
            F0 = 1.0 / value
            return (f"{term.what}, F0 = {_g(F0)} N ({v}): EI {100 * value * (Fmax - Fmin) / (1 + value * Fmin):+.3g} % "
                    f"from {Fmin:g} N to {Fmax:g} N")
    if term.name == "EI-mode":
        q = np.pi / ctx["span_m"]
        return f"{term.what}, {v}: EI of mode 3 {100 * value * (3 * q) ** 2:+.3g} % over mode 1's {100 * value * q**2:+.3g} %"
    if term.name == "mass-per-length":
        return f"{term.what}, {v} ({100 * value / ctx['rho_kg_m']:+.3g} % of {ctx['rho_kg_m']:g} kg/m)"
    if term.name == "span-length":
        return f"{term.what}, {v} ({100 * value / ctx['span_m']:+.3g} % of {ctx['span_m']:g} m)"
    if term.name == "tension-scale":
        return f"{term.what}, {v}: span force = {_g(1 + value, 5)} x the written tension"
    if term.position_m is not None:
        return f"{term.what}, {v}"
    return f"{term.what}, {v}"


# ---- the whole discovery ------------------------------------------------------------------------

def discover_frequencies(baseline, table, cfg, *, model, effects) -> dict:
    """The discovery object (docs/model.md §5) for a ``fit-ei`` result ``baseline`` of ``table``
    (:class:`~beltid.io.types.FrequencyTable`) with ``model`` and enabled ``effects``."""
    from beltid.identify import diagnose

    if model not in ("string", "span"):
        raise InputError(f"discover is defined for the string and span models, not '{model}': "
                         "the library's terms are perturbations of the span FE's matrices, "
                         "which the ANCF drive does not take (docs/model.md §5); discover on "
                         "the same table with --model span", column="--model")
    if not baseline.success:
        raise InputError("the fit did not converge: there is no optimum to discover from",
                         column="--discover")
    effects = dict(effects or {})
    ctx = span_ei.effect_context(cfg, model)
    specs, fixed = span_ei.parameter_specs(model, effects, cfg, ctx)
    names = [s.name for s in specs]
    x0 = [baseline.parameters[nm].value for nm in names]
    typical = [s.typical if s.typical else (abs(s.start) or 1.0) for s in specs]
    predict = span_ei.make_predictor(model, cfg, fixed, None, effects, ctx)
    F, mode, f = table.tension_N, np.asarray(table.mode, dtype=int), table.frequency_Hz
    n = len(f)
    _, w = lsq.weights(table.uncertainty_Hz, n)
    f_fit = predict(dict(zip(names, x0)), F, mode)
    library = frequency_library(ctx["span_m"])
    S, _ = library_sensitivities(library, dict(zip(names, x0)), F, mode, ctx=ctx,
                                 effects=effects, fixed=fixed, model=model)
    J = baseline_jacobian(predict, names, x0, typical, F, mode)

    y = (f - f_fit) * w
    Q0 = _basis(J * w[:, None])
    e0 = y - Q0 @ (Q0.T @ y)
    Sw = S * w[:, None]
    C0 = Sw - Q0 @ (Q0.T @ Sw)
    separable = np.linalg.norm(C0, axis=0) > SEPARABLE * np.maximum(np.linalg.norm(Sw, axis=0), 1e-300)
    C0 = np.where(separable, C0, 0.0)
    same = _equivalent(C0, separable)
    C0 = np.where([j not in same for j in range(len(library))], C0, 0.0)
    rng = np.random.default_rng(SEED)
    sel = _Selector(e0, C0, Q0, [t.sign for t in library], len(names), rng)
    steps = sel.forward(e0)
    k = len(steps)

    # every subset up to MAX_TERMS, ranked by AICc
    ranked = []
    for kk in range(MAX_TERMS + 1):
        idx, theta, rss = sel.subsets(kk)
        a = sel.aicc(rss, kk)
        for i in range(len(idx)):
            if np.isfinite(a[i]) and all(separable[idx[i]]) and not any(j in same for j in idx[i]):
                res = (e0 - C0[:, idx[i]] @ theta[i]) / w
                ranked.append((float(a[i]), tuple(int(j) for j in idx[i]), theta[i],
                               float(np.sqrt(np.mean(res**2)))))
    ranked.sort(key=lambda t: t[0])
    base_aicc = next(r[0] for r in ranked if r[1] == ())
    best_k = [r for r in ranked if len(r[1]) == k]
    chosen = list(best_k[0][1]) if k and best_k else []
    theta = _coefficients(e0, C0, chosen, sel.sign)
    stab = _stability(sel, chosen, theta, library, rng) if chosen else np.zeros(0)
    unstable = [{"term": library[j].label, "stability": float(st)}
                for j, st in zip(chosen, stab) if st < STABLE]
    if unstable:
        keep = [i for i in range(len(chosen)) if stab[i] >= STABLE]
        chosen, stab = [chosen[i] for i in keep], stab[keep]
        theta = _coefficients(e0, C0, chosen, sel.sign)
        ok = [i for i, j in enumerate(chosen) if j in set(_feasible(e0, C0, chosen, sel.sign))]
        chosen, stab = [chosen[i] for i in ok], stab[ok]
        theta = _coefficients(e0, C0, chosen, sel.sign)

    noise = diagnose.noise_model(baseline)
    base_cons = diagnose.consistency(baseline, noise)
    out = {
        "model": model,
        "baseline": {"effects": list(effects), "rms_residual": baseline.rms_residual,
                     "aicc": float(baseline.extra.get("fit", {}).get("aicc", np.nan)),
                     "n_points": n, "noise": {k_: v for k_, v in noise.items() if k_ != "sigma"},
                     "test": base_cons},
        "library": [{"term": t.label, "parameter": t.param, "unit": t.unit, "what": t.what,
                     "hook": t.hook, "catalogue": t.catalogue, "separable": bool(separable[j]),
                     "indistinguishable_from": library[same[j]].label if j in same else None,
                     "explained": _explained(e0, C0[:, j], t.sign),
                     "first_order_value": _coef(e0, C0[:, j])}
                    for j, t in enumerate(library)],
        "steps": [{"term": library[j].label, "explained": t, "threshold": c} for j, t, c in steps],
        "method": {"selection": "forward steps against the pure-noise maximum over the library, "
                                "then the best subset of that size by AICc",
                   "alpha": ALPHA, "null_draws": N_NULL, "bootstrap": N_BOOT,
                   "stability_min": STABLE, "max_terms": MAX_TERMS,
                   "sensitivities": "first-order eigen-perturbation phi^T (dK - omega^2 dM) phi "
                                    "of the span FE, one eigen-solve per tension"},
        "unstable": unstable,
        "not_in_library": ["the drive model (no matrix hook: use --model span)",
                           "damping and longitudinal terms (discover runs on fit-ei results)"],
    }
    sel_key = tuple(sorted(chosen))
    out["runners_up"] = [{"terms": [library[j].label for j in r[1]],
                          "delta_aicc_vs_selected": r[0] - (next((q[0] for q in ranked if q[1] == sel_key), base_aicc)),
                          "rms_first_order_Hz": r[3]}
                         for r in ranked if r[1] != sel_key][:N_RUNNERS]
    if not chosen:
        out.update(selected=[], refit=None, verdict="nothing-found",
                   summary=("nothing found: no term of the library (" + str(int(separable.sum()))
                            + " separable terms) explains part of the residuals beyond what pure "
                            f"noise would (level {ALPHA})" + (
                                "; " + ", ".join(f"{u['term']} was selected in only "
                                                 f"{100 * u['stability']:.0f} % of the resamples"
                                                 for u in unstable) if unstable else "")))
        return out

    # exact refit: the selected terms as transient effects, with the baseline's parameters
    taken, terms_eff, starts = set(), [], dict(zip(names, x0))
    for j, th in zip(chosen, theta):
        t = library[j]
        nm = _effect_name(t, taken)
        taken.add(nm)
        terms_eff.append((j, t, nm))
        eff = term_effect(t, nm, float(th), ctx["span_m"])
        starts[f"{nm}.{t.param}"] = float(th)
        if t.position_m is not None:
            starts[f"{nm}.position_m"] = float(t.position_m)
        terms_eff[-1] = (j, t, nm, eff)
    with EFFECTS.transient([e for *_, e in terms_eff]):
        refit = span_ei.fit_ei(table, model, cfg, {**effects, **{nm: {} for _, _, nm, _ in terms_eff}},
                               starts=starts)
        patterns = diagnose.residual_patterns(refit, model)
    cons = diagnose.consistency(refit, noise)
    d_aicc = float(refit.extra["fit"]["aicc"] - baseline.extra["fit"]["aicc"])
    selected = []
    for (j, t, nm, _), th, st in zip(terms_eff, theta, stab):
        p = refit.parameters[f"{nm}.{t.param}"]
        row = {"term": t.label, "name": t.name, "effect": nm, "parameter": f"{nm}.{t.param}",
               "short_name": t.param, "value": p.value, "std": p.std, "unit": t.unit,
               "first_order_value": float(th), "stability": float(st), "hook": t.hook,
               "catalogue": t.catalogue, "what": t.what, "signature": t.signature,
               "patterns": list(t.patterns),
               "indistinguishable_from": [library[i].label for i, r in same.items() if r == j],
               "reading": reading(t, p.value, p.std, ctx, F),
               "shift_Hz": [{"tension_N": float(a), "mode": int(b), "df_Hz": float(c)}
                            for a, b, c in zip(F, mode, S[:, j] * p.value)]}
        if t.position_m is not None:
            q = refit.parameters[f"{nm}.position_m"]
            row["position_m"] = {"value": q.value, "std": q.std, "unit": "m",
                                 "mirror_m": ctx["span_m"] - q.value}
            row["reading"] += (f" at x = {_g(q.value)} ± {_g(q.std, 2)} m from the left end (or "
                               f"its mirror {_g(ctx['span_m'] - q.value)} m: a symmetric span "
                               "cannot tell them apart)")
        if t.catalogue:
            row["reading"] += f"; the catalogue's '{t.catalogue}' is this term: --effect {t.catalogue}"
        if row["indistinguishable_from"]:
            row["reading"] += ("; these data cannot tell it from: "
                               + ", ".join(row["indistinguishable_from"]))
        selected.append(row)
    ok = bool(refit.success and d_aicc < diagnose.CLEARLY_BETTER)
    if ok and cons["consistent"]:
        verdict = "adequate"
    elif ok:
        verdict = "partial"
    else:
        verdict = "not-confirmed"
    words = {"adequate": "the exact refit brings the residuals to the noise",
             "partial": "the exact refit lowers the AICc clearly but leaves residuals above the noise",
             "not-confirmed": "the exact refit does not confirm the first-order selection"}
    out.update(
        selected=selected, verdict=verdict,
        refit={"effects": list(refit.effects), "success": bool(refit.success),
               "rms_residual": refit.rms_residual, "delta_aicc": d_aicc,
               "p_value": cons.get("p_value"), "consistent_with_noise": cons.get("consistent"),
               "parameters": {k_: p.to_dict() for k_, p in refit.parameters.items()},
               "patterns": patterns if verdict != "adequate" else [],
               "warnings": list(refit.warnings)},
        summary=(f"{verdict}: " + "; ".join(
            f"{s['reading']} (stability {100 * s['stability']:.0f} %)" for s in selected)
            + f"; {words[verdict]} (RMS {baseline.rms_residual:.4g} -> {refit.rms_residual:.4g}, "
              f"dAICc {d_aicc:.1f}" + (f", p = {cons['p_value']:.2g}" if cons.get("p_value") is not None else "")
            + ")"))
    return out


def _equivalent(C, separable, tol=1e-6) -> dict:
    """{term index: index of an earlier term whose baseline-projected column is the same up to a
    factor (|cos| > 1 - tol)}: the data cannot tell them apart."""
    nrm = np.linalg.norm(C, axis=0)
    U = C / np.where(nrm > 0, nrm, 1.0)
    out = {}
    for j in range(C.shape[1]):
        if not separable[j]:
            continue
        for i in range(j):
            if separable[i] and i not in out and abs(float(U[:, i] @ U[:, j])) > 1 - tol:
                out[j] = i
                break
    return out


def _feasible(e, C, chosen, sign) -> list:
    """``chosen`` less the terms whose joint least-squares coefficient has the wrong physical
    sign (dropped one at a time, the worst first)."""
    chosen = list(chosen)
    while chosen:
        th = np.linalg.lstsq(C[:, chosen], e, rcond=None)[0]
        sg = np.asarray(sign, dtype=float)[chosen]
        bad = np.where((sg != 0) & (sg * th <= 0))[0]
        if not bad.size:
            break
        chosen.pop(int(bad[np.argmin(sg[bad] * th[bad])]))
    return chosen


def _coefficients(e, C, chosen, sign):
    """First-order least-squares coefficients of the chosen columns."""
    if not chosen:
        return np.zeros(0)
    return np.linalg.lstsq(C[:, chosen], e, rcond=None)[0]


def _explained(e, c, sign) -> float:
    """Share of ||e||^2 the column c explains alone (one-sided for terms of one sign)."""
    nc2 = float(c @ c)
    ee = float(e @ e)
    if nc2 <= 0 or ee <= 0:
        return 0.0
    p = float(c @ e)
    if sign and sign * p < 0:
        return 0.0
    return p * p / nc2 / ee


def _coef(e, c):
    nc2 = float(c @ c)
    return float(c @ e) / nc2 if nc2 > 0 else None


__all__ = ["ALPHA", "MAX_TERMS", "N_BOOT", "N_NULL", "STABLE", "discover_frequencies",
           "library_sensitivities", "reading", "term_effect"]
