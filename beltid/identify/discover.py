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

    def forward(self, e, max_steps=MAX_TERMS):
        """[(term index, statistic, threshold)] of the forward steps that pass."""
        chosen, steps = [], []
        while len(chosen) < max_steps:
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

def _linearise(library, current, cur_effects, table, cfg, model, ctx, w):
    """The fit ``current`` linearised at its optimum: its weighted residual and library columns
    with its own parameters' directions projected out (module docstring, 1.)."""
    specs, fixed = span_ei.parameter_specs(model, cur_effects, cfg, ctx)
    names = [s.name for s in specs]
    x0 = [current.parameters[nm].value for nm in names]
    typical = [s.typical if s.typical else (abs(s.start) or 1.0) for s in specs]
    predict = span_ei.make_predictor(model, cfg, fixed, None, cur_effects, ctx)
    F, mode, f = table.tension_N, np.asarray(table.mode, dtype=int), table.frequency_Hz
    values = dict(zip(names, x0))
    S, _ = library_sensitivities(library, values, F, mode, ctx=ctx, effects=cur_effects,
                                 fixed=fixed, model=model)
    J = baseline_jacobian(predict, names, x0, typical, F, mode)
    y = (f - predict(values, F, mode)) * w
    Q0 = _basis(J * w[:, None])
    Sw = S * w[:, None]
    C0 = Sw - Q0 @ (Q0.T @ Sw)
    separable = (np.linalg.norm(C0, axis=0)
                 > SEPARABLE * np.maximum(np.linalg.norm(Sw, axis=0), 1e-300))
    C0 = np.where(separable, C0, 0.0)
    same = _equivalent(C0, separable)
    C0 = np.where([j not in same for j in range(len(library))], C0, 0.0)
    return {"e0": y - Q0 @ (Q0.T @ y), "C0": C0, "Q0": Q0, "S": S, "separable": separable,
            "same": same, "n_params": len(names), "values": values}


def _family(library, j):
    """The stability family of term j: the point-mass grid is one."""
    return library[j].name if library[j].position_m is not None else j


def _step_stability(sel: _Selector, j, theta, library, rng) -> float:
    """Share of wild-bootstrap resamples (Rademacher signs on the residuals of the first-order
    model with term j) whose first forward step selects term j's family."""
    fitted = sel.C0[:, j] * theta
    res = sel.e0 - fitted
    fam = _family(library, j)
    hits = 0
    for _ in range(N_BOOT):
        e = fitted + res * rng.choice((-1.0, 1.0), size=sel.n)
        e -= sel.Q0 @ (sel.Q0.T @ e)
        got = sel.forward(e, max_steps=1)
        hits += bool(got) and _family(library, got[0][0]) == fam
    return hits / N_BOOT


def discover_frequencies(baseline, table, cfg, *, model, effects) -> dict:
    """The discovery object (docs/model.md §5) for a ``fit-ei`` result ``baseline`` of ``table``
    (:class:`~beltid.io.types.FrequencyTable`) with ``model`` and enabled ``effects``.

    Terms are selected one at a time (module docstring, 2.-4.): at each step the current model
    (the baseline with the terms selected so far, refitted exactly) is linearised again, so that a
    term whose effect is not linear in its parameter (a point mass whose position the exact refit
    moves off the grid) leaves no first-order remainder for the next step to mistake for another
    term."""
    from contextlib import ExitStack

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
    F, mode = table.tension_N, np.asarray(table.mode, dtype=int)
    n = len(table.frequency_Hz)
    _, w = lsq.weights(table.uncertainty_Hz, n)
    library = frequency_library(ctx["span_m"])
    rng = np.random.default_rng(SEED)
    noise = diagnose.noise_model(baseline)
    base_cons = diagnose.consistency(baseline, noise)
    base_aicc = float(baseline.extra["fit"]["aicc"])

    current, cur_effects = baseline, dict(effects)
    chosen = []            # (library index, term, effect name, stage record)
    steps, unstable, rejected, runners = [], [], [], []
    lin0 = None
    with ExitStack() as stack:
        for stage in range(MAX_TERMS):
            lin = _linearise(library, current, cur_effects, table, cfg, model, ctx, w)
            for j, *_ in chosen:
                lin["C0"][:, j] = 0.0
            if lin0 is None:
                lin0 = lin
            sel = _Selector(lin["e0"], lin["C0"], lin["Q0"], [t.sign for t in library],
                            lin["n_params"], rng)
            if stage == 0:
                runners = _runners_up(sel, lin, library, w)
            ex = np.array([_explained(lin["e0"], lin["C0"][:, j], t.sign)
                           for j, t in enumerate(library)])
            crit = sel.critical([])
            top = [{"term": library[j].label, "explained": float(ex[j])}
                   for j in np.argsort(-ex)[:3] if ex[j] > 0]
            got = sel.forward(lin["e0"], max_steps=1)
            record = {"step": stage + 1, "threshold": crit, "best_candidates": top}
            if not got:
                record["result"] = "no term beats the pure-noise threshold"
                steps.append(record)
                break
            j = got[0][0]
            t = library[j]
            theta = _coef(lin["e0"], lin["C0"][:, j])
            stab = _step_stability(sel, j, theta, library, rng)
            record.update(term=t.label, explained=float(ex[j]), stability=stab,
                          first_order_value=theta)
            if stab < STABLE:
                record["result"] = f"unstable (selected in {100 * stab:.0f} % of the resamples)"
                rival = next((c for c in top if c["term"] != t.label
                              and not c["term"].startswith(t.name + "@")), None)
                unstable.append({"term": t.label, "stability": stab, "rival": rival})
                steps.append(record)
                break
            nm = _effect_name(t, {c[2] for c in chosen})
            eff = term_effect(t, nm, theta, ctx["span_m"])
            stack.enter_context(EFFECTS.transient([eff]))
            starts = {**{k_: p.value for k_, p in current.parameters.items()},
                      f"{nm}.{t.param}": theta}
            if t.position_m is not None:
                starts[f"{nm}.position_m"] = t.position_m
            trial = span_ei.fit_ei(table, model, cfg, {**cur_effects, nm: {}}, starts=starts)
            d_step = float(trial.extra["fit"]["aicc"] - current.extra["fit"]["aicc"])
            record["delta_aicc_exact"] = d_step
            if not (trial.success and d_step < diagnose.CLEARLY_BETTER):
                record["result"] = ("the exact refit does not confirm it (dAICc "
                                    f"{d_step:.1f}{'' if trial.success else ', not converged'})")
                rejected.append({"term": t.label, "delta_aicc": d_step,
                                 "success": bool(trial.success)})
                steps.append(record)
                break
            record["result"] = "selected"
            steps.append(record)
            chosen.append((j, t, nm, record, lin["S"][:, j].copy(), lin["same"]))
            current, cur_effects = trial, {**cur_effects, nm: {}}

    out = {
        "model": model,
        "rig": {"span_m": ctx["span_m"], "rho_kg_m": ctx["rho_kg_m"], "ribs": ctx["ribs"]},
        "baseline": {"effects": list(effects), "rms_residual": baseline.rms_residual,
                     "aicc": base_aicc, "n_points": n,
                     "noise": {k_: v for k_, v in noise.items() if k_ != "sigma"},
                     "test": base_cons},
        "library": [{"term": t.label, "parameter": t.param, "unit": t.unit, "what": t.what,
                     "hook": t.hook, "catalogue": t.catalogue,
                     "separable": bool(lin0["separable"][j]),
                     "indistinguishable_from": (library[lin0["same"][j]].label
                                                if j in lin0["same"] else None),
                     "explained": _explained(lin0["e0"], lin0["C0"][:, j], t.sign),
                     "first_order_value": _coef(lin0["e0"], lin0["C0"][:, j])}
                    for j, t in enumerate(library)],
        "steps": steps,
        "runners_up": runners,
        "unstable": unstable, "not_confirmed": rejected,
        "method": {"selection": "forward steps, each against the pure-noise maximum over the "
                                "library and relinearised after the exact refit of the last",
                   "alpha": ALPHA, "null_draws": N_NULL, "bootstrap": N_BOOT,
                   "stability_min": STABLE, "max_terms": MAX_TERMS,
                   "sensitivities": "first-order eigen-perturbation phi^T (dK - omega^2 dM) phi "
                                    "of the span FE, one eigen-solve per tension"},
        "not_in_library": ["the drive model (no matrix hook: discover on --model span)",
                           "damping and longitudinal terms (discover runs on fit-ei results)"],
    }
    if not chosen:
        why = ("no term of the library (" + str(int(lin0["separable"].sum()))
               + " separable terms) explains part of the residuals beyond what pure noise would "
               f"(level {ALPHA})")
        if unstable:
            u = unstable[0]
            why = (f"{u['term']} passes the test but is selected in only "
                   f"{100 * u['stability']:.0f} % of the resamples" + (
                       f" ({u['rival']['term']} explains almost as much of the residual: "
                       f"{100 * u['rival']['explained']:.0f} % against "
                       f"{100 * steps[-1]['explained']:.0f} %)" if u.get("rival") else ""))
        if rejected:
            why = (f"{rejected[0]['term']} passes the first-order test but its exact refit does "
                   f"not confirm it (dAICc {rejected[0]['delta_aicc']:.1f})")
        out.update(selected=[], refit=None, verdict="nothing-found", summary="nothing found: " + why)
        return out

    refit = current
    patterns = diagnose.residual_patterns(refit, model)
    patterns = [{**p_, "effects_in_catalogue": [e for e in p_["effects_in_catalogue"]
                                                if e not in cur_effects or e in effects]}
                for p_ in patterns]
    cons = diagnose.consistency(refit, noise)
    d_aicc = float(refit.extra["fit"]["aicc"] - base_aicc)
    selected = []
    for j, t, nm, record, s_col, same in chosen:
        p = refit.parameters[f"{nm}.{t.param}"]
        label = t.label
        if t.position_m is not None:
            label = f"{t.name}@{refit.parameters[f'{nm}.position_m'].value:.4g}m"
        row = {"term": label, "name": t.name, "effect": nm, "parameter": f"{nm}.{t.param}",
               "sign": t.sign,
               "short_name": t.param, "value": p.value, "std": p.std, "unit": t.unit,
               "first_order_value": record["first_order_value"], "stability": record["stability"],
               "hook": t.hook, "catalogue": t.catalogue, "what": t.what,
               "signature": t.signature, "patterns": list(t.patterns),
               "indistinguishable_from": [library[i].label for i, r in same.items() if r == j],
               "reading": reading(t, p.value, p.std, ctx, F),
               "shift_Hz": [{"tension_N": float(a), "mode": int(b), "df_Hz": float(c)}
                            for a, b, c in zip(F, mode, s_col * p.value)]}
        if t.position_m is not None:
            q = refit.parameters[f"{nm}.position_m"]
            row["position_m"] = {"value": q.value, "std": q.std, "unit": "m",
                                 "mirror_m": ctx["span_m"] - q.value}
            row["reading"] += (f" at x = {_g(q.value)} ± {_g(q.std, 2)} m from the left end (or "
                               f"its mirror {_g(ctx['span_m'] - q.value)} m: a symmetric span "
                               "cannot tell them apart)")
        if t.catalogue:
            row["reading"] += (f"; the catalogue's '{t.catalogue}' is this term: --effect "
                               f"{t.catalogue}")
        if row["indistinguishable_from"]:
            row["reading"] += ("; these data cannot tell it from: "
                               + ", ".join(row["indistinguishable_from"]))
        selected.append(row)
    if cons["consistent"]:
        verdict = "adequate"
    else:
        verdict = "partial"
    words = {"adequate": "the exact refit brings the residuals to the noise",
             "partial": "the exact refit lowers the AICc clearly but leaves residuals above the noise"}
    pv = cons.get("p_value")
    out.update(
        selected=selected, verdict=verdict,
        refit={"effects": list(refit.effects), "success": bool(refit.success),
               "rms_residual": refit.rms_residual, "delta_aicc": d_aicc,
               "p_value": pv, "consistent_with_noise": cons.get("consistent"),
               "parameters": {k_: p.to_dict() for k_, p in refit.parameters.items()},
               "patterns": patterns if verdict != "adequate" else [],
               "warnings": list(refit.warnings)},
        summary=(f"{verdict}: " + "; ".join(
            f"{s_['reading']} (stability {100 * s_['stability']:.0f} %)" for s_ in selected)
            + f"; {words[verdict]} (RMS {baseline.rms_residual:.4g} -> {refit.rms_residual:.4g}, "
              f"dAICc {d_aicc:.1f}" + (f", p = {pv:.2g}" if pv is not None else "") + ")"
            + (f"; the baseline was already consistent with the noise (p = "
               f"{base_cons['p_value']:.2g})" if base_cons.get("consistent") else "")))
    return out


def _runners_up(sel: _Selector, lin, library, w) -> list:
    """The best two subsets of each size up to MAX_TERMS at the baseline by first-order AICc
    (relative to the baseline's), with their first-order RMS in Hz: what the forward steps
    weighed, including what they did not take."""
    ranked = []
    base = None
    for kk in range(MAX_TERMS + 1):
        idx, theta, rss = sel.subsets(kk)
        a = sel.aicc(rss, kk)
        for i in range(len(idx)):
            if kk == 0:
                base = float(a[i])
                continue
            if np.isfinite(a[i]) and all(np.linalg.norm(lin["C0"][:, j]) > 0 for j in idx[i]):
                res = (lin["e0"] - lin["C0"][:, idx[i]] @ theta[i]) / w
                ranked.append((float(a[i]), [library[j].label for j in idx[i]],
                               float(np.sqrt(np.mean(res**2)))))
    out = []
    for kk in range(1, MAX_TERMS + 1):           # the best two of every size
        best = sorted((r for r in ranked if len(r[1]) == kk), key=lambda r: r[0])[:2]
        out += [{"terms": r[1], "delta_aicc_first_order": r[0] - base, "rms_first_order_Hz": r[2]}
                for r in best]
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
