"""Curated mutation testing of the formula modules: break one formula at a time, run the tests that
should see it, report the mutations no test catches (survivors).

Each mutant is (id, file, original snippet, mutated snippet, test globs). For every mutant a fresh
temporary copy of the working tree gets the one replacement, and pytest runs the matching test files
of that copy (``-x -m "not slow"``, ``PYTHONPATH`` = the copy, so console scripts spawned by the
tests import the mutated package too). A mutant is *killed* when pytest fails, *survives* when it
passes. The tree this script runs from is never modified.

Why a curated list beside mutmut (``pip install '.[mutation]'``, configured in pyproject.toml
``[tool.mutmut]``; ``scripts/mutation.sh`` runs it): mutmut's exhaustive mutants of the formula
modules number in the thousands, each needing a test run — days on the 2-core reference machine.
These are the formulas whose error would change a result (a parameter, its 1-sigma, a
frequency, a ranking, a verdict, which run is compared) by more than its stated uncertainty: 24
from issue 16, 24 survivors of issue 26 (error bars, the diagnosis's statistics, bookkeeping) and
more of their kind.

    python scripts/mutants.py                 # all mutants
    python scripts/mutants.py --only ea_std decay_cov   # some
    python scripts/mutants.py --list
    python scripts/mutants.py --slow          # include @pytest.mark.slow tests
    python scripts/mutants.py --json out.json # machine-readable report

Exit status 0 when no mutant survives, 1 otherwise.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

LONG = ["tests/identify/test_longitudinal*.py", "tests/cli/test_fit_longitudinal*.py",
        "tests/cli/test_*numbers.py"]
DECAY = ["tests/signal/test_decay*.py", "tests/signal/test_sinusoids*.py",
         "tests/identify/test_longitudinal*.py", "tests/signal/test_*reference.py"]
SPAN = ["tests/identify/test_span_ei*.py", "tests/identify/test_*reference.py",
        "tests/cli/test_fit_ei*.py", "tests/cli/test_*numbers.py"]
H1 = ["tests/signal/test_h1*.py", "tests/signal/test_circle_fit*.py",
      "tests/signal/test_*reference.py", "tests/cli/test_frf*.py", "tests/cli/test_*numbers.py"]
DRIVE = ["tests/identify/test_drive*.py", "tests/ancf/test_drive.py", "tests/cli/test_*numbers.py"]
CAL_EI = ["tests/calibration/test_fit_ei_calibration.py"]
CAL_RAY = ["tests/calibration/test_fit_rayleigh_calibration.py"]
CAL_CIRCLE = ["tests/calibration/test_circle_fit_calibration.py"]
CAL_FREQ = ["tests/calibration/test_frequencies_calibration.py"]
DIAG = ["tests/identify/test_diagnose_statistics.py"]
COMPARE = ["tests/report/test_compare_history.py"]
FRF_SWEEP = ["tests/ancf/test_frf_reduced.py", "tests/ancf/test_drive.py",
             "tests/cli/test_simulate_cli.py"]
FRF_ROUTE = ["tests/identify/test_rayleigh_frf_route.py", "tests/cli/test_fit_rayleigh_cli.py"]

#: (id, file, original, mutated, test globs); original/mutated may be lists of alternatives (the
#: first original found exactly once is used), so that the list survives refactors of the code
MUTANTS = [
    # --- survivors named in issue 16
    ("ea_std", "beltid/models/belt_weight.py",
     "EA_std = 2.0 * omega0 * mL * omega0_std", "EA_std = omega0 * mL * omega0_std", LONG),
    ("ca_cov_sign", "beltid/models/belt_weight.py",
     "+ 2 * g_w * g_d * cov", "- 2 * g_w * g_d * cov", LONG),
    ("decay_cov_sign", "beltid/signal/damped_sinusoids.py",
     "G[i + 1, i], G[i + 1, i + 1] = -sg[k] * wd[k] / wn[k] ** 3",
     "G[i + 1, i], G[i + 1, i + 1] = sg[k] * wd[k] / wn[k] ** 3", DECAY),
    ("birge", "beltid/identify/longitudinal.py",
     "    sf = sf * np.sqrt(max(1.0, np.nan_to_num(chi_f, nan=1.0)))\n"
     "    sz = sz * np.sqrt(max(1.0, np.nan_to_num(chi_z, nan=1.0)))\n", "", LONG),
    ("tension_offset", "beltid/effects/tension_offset.py",
     ["scale * np.asarray(tension_N, dtype=float) + dF_N",
      "return scale * np.asarray(tension_N, dtype=float) + dF\n"],
     ["scale * (np.asarray(tension_N, dtype=float) + dF_N)",
      "return scale * (np.asarray(tension_N, dtype=float) + dF)\n"], SPAN),
    ("end_spring_one_end", "beltid/models/beam_fe.py",
     "K[-1, -1] += k_theta", "K[-1, -1] += 2 * k_theta", SPAN),
    ("aicc_penalty", "beltid/identify/lsq.py",
     ["aic = n * np.log(rss / n) + 2 * k",
      "return float(neg2_log_likelihood + 2 * k + 2 * k * (k + 1) / (n - k - 1))"],
     ["aic = n * np.log(rss / n) + k",
      "return float(neg2_log_likelihood + k + k * (k + 1) / (n - k - 1))"], SPAN),
    ("leakage_bias", "beltid/signal/h1.py",
     "return DAMPING_BIAS_COEFFICIENT * (be / np.asarray(half_power_bandwidth_Hz, dtype=float)) ** 2",
     "return 0.5 * DAMPING_BIAS_COEFFICIENT * (be / np.asarray(half_power_bandwidth_Hz, dtype=float)) ** 2",
     H1),
    ("logdec_hypot", "beltid/signal/decay.py",
     "return float(sigma / np.hypot(wd, sigma))", "return float(sigma / wd)", DECAY),
    ("drive_EA", "beltid/models/drive.py",
     'EA=mat["EA"], cA=mat["cA"]', 'EA=mat["EA"] / 5, cA=mat["cA"]', DRIVE),
    ("drive_rho", "beltid/models/drive.py",
     'rho=mat["rho"], **drive_rig_options', 'rho=mat["rho"] * 1.05, **drive_rig_options', DRIVE),
    # --- formulas the suite already checked against closed forms
    ("eq10_damping", "beltid/models/belt_weight.py",
     "return cA_Ns / (2.0 * np.sqrt(", "return cA_Ns / (np.sqrt(", LONG),
    ("eq10_cA", "beltid/models/belt_weight.py",
     "cA = 2.0 * delta * mL * omega0", "cA = delta * mL * omega0", LONG),
    ("clamp_length", "beltid/effects/clamp_compliance.py",
     "Le = np.asarray(length_m, dtype=float) + dL", "Le = np.asarray(length_m, dtype=float) - dL",
     LONG),
    ("eq11_string_term", "beltid/models/span.py",
     "F / rho_kg_m * (i / (2 * span_m)) ** 2", "F / rho_kg_m * (i / span_m) ** 2", SPAN),
    ("string_model", "beltid/models/string.py",
     "np.asarray(mode) / (2.0 * span_m)", "np.asarray(mode) / span_m", SPAN),
    ("fe_geometric_stiffness", "beltid/models/beam_fe.py",
     ["K = EI * self.Kb + F * self.Kg", "K = EI * self._Kb + F * self._Kg"],
     ["K = EI * self.Kb + 0.98 * F * self.Kg", "K = EI * self._Kb + 0.98 * F * self._Kg"], SPAN),
    ("added_mass", "beltid/models/beam_fe.py",
     ["M[np.ix_(d, d)] += m * np.outer(N, N)", "+= m * np.outer(N[ok], N[ok])",
      "M.flat[flat] += m * NN"],
     ["M[np.ix_(d, d)] += 0.5 * m * np.outer(N, N)", "+= 0.5 * m * np.outer(N[ok], N[ok])",
      "M.flat[flat] += 0.5 * m * NN"], SPAN),
    ("damped_frequency", "beltid/signal/damped_sinusoids.py",
     "wd = wn * np.sqrt(1.0 - z**2)", "wd = wn * np.sqrt(1.0 - 2 * z**2)", DECAY),
    ("sinusoid_amplitude", "beltid/signal/damped_sinusoids.py",
     "A = np.hypot(a, b)", "A = np.abs(a)", DECAY),
    ("h1_random_error", "beltid/signal/h1.py",
     "np.sqrt(2.0 * n_effective))", "np.sqrt(n_effective))", H1),
    ("circle_fit_eq12", "beltid/signal/circle_fit.py",
     "surf = (fa[:, None] ** 2 - fb[None, :] ** 2) / (fr**2 * (tan_a + tan_b))",
     "surf = (fa[:, None] ** 2 - fb[None, :] ** 2) / (fr**2 * (tan_a + 0.9 * tan_b))", H1),
    ("ancf_axial_tangent", "beltid/ancf/element.py",
     "iso = s[..., None, None] * np.eye(2)", "iso = 0.5 * s[..., None, None] * np.eye(2)",
     ["tests/ancf/test_element.py", "tests/ancf/test_tangents.py"]),
    ("ga_gamma", "beltid/ancf/integrate.py",
     "gamma = 0.5 + alpha_f - alpha_m", "gamma = 0.5 + alpha_f - 0.9 * alpha_m",
     ["tests/ancf/test_integrate.py"]),
    # --- survivors named in issue 26: error bars
    ("lsq_birge_removed", "beltid/identify/lsq.py",
     ["s2 = max(1.0, chi2 / dof) if dof > 0 else 1.0",
      "return max(1.0, chi2 / dof) if dof > 0 else 1.0"],
     ["s2 = 1.0 if dof > 0 else 1.0", "return 1.0 if dof > 0 else 1.0"], CAL_EI),
    ("lsq_birge_unfloored", "beltid/identify/lsq.py",
     ["s2 = max(1.0, chi2 / dof) if dof > 0 else 1.0",
      "return max(1.0, chi2 / dof) if dof > 0 else 1.0"],
     ["s2 = chi2 / dof if dof > 0 else 1.0", "return chi2 / dof if dof > 0 else 1.0"], CAL_EI),
    ("time_route_dof", "beltid/identify/span_ei.py",
     "s2 = lsq.covariance_scale(float(rw @ rw), len(r) - J.shape[1], known)",
     "s2 = lsq.covariance_scale(float(rw @ rw), len(r), known)", CAL_EI),
    ("frf_time_birge_removed", "beltid/identify/rayleigh.py",
     "cov = np.linalg.pinv(Jw.T @ Jw) * s2", "cov = np.linalg.pinv(Jw.T @ Jw)", CAL_RAY),
    ("longitudinal_dof_z", "beltid/identify/longitudinal.py",
     "dof_f, dof_z = n - p_f, n - 1", "dof_f, dof_z = n - p_f, n", LONG),
    ("circle_pairs_independent", "beltid/signal/circle_fit.py",
     ["var = float(Cv.sum()) / m**2", "var = cv_sum / m**2"],
     ["var = float(np.trace(Cv)) / m**2",
      "var = s2 * float(np.einsum('ij,ij->', Gx @ R, Gx) + np.einsum('ij,ij->', Gy @ R, Gy)) / m**2"],
     CAL_CIRCLE),
    ("circle_local_noise_ignored", "beltid/signal/circle_fit.py",
     "s2 = max(s2, local)", "s2 = s2 + 0.0 * local", CAL_CIRCLE),
    ("circle_gradient_fr_term", "beltid/signal/circle_fit.py",
     "de_a, de_b, de_f = -e * sa / den, -e * sb / den, -2.0 * e / fr",
     "de_a, de_b, de_f = -e * sa / den, -e * sb / den, -1.0 * e / fr", CAL_CIRCLE),
    ("frequencies_residual_notch", "beltid/signal/frequencies.py",
     "NOTCH_LOBES = 2.0", "NOTCH_LOBES = 0.0", CAL_FREQ),
    ("frequencies_consensus_weights", "beltid/signal/frequencies.py",
     "1.0 / np.where(s > 0, s, 1.0) ** 2", "1.0 / np.where(s > 0, s, 1.0)", CAL_FREQ),
    # --- survivors named in issue 26: the diagnosis
    ("chi2_dof", "beltid/identify/diagnose.py", "dof = max(n - p, 1)", "dof = max(n, 1)", DIAG),
    ("lack_of_fit_numerator", "beltid/identify/diagnose.py",
     "Fst = max(rss - ss, 0.0) / d1 / (ss / dof_s)", "Fst = rss / d1 / (ss / dof_s)", DIAG),
    ("pattern_sigma", "beltid/identify/diagnose.py", "PATTERN_SIGMA = 3.0", "PATTERN_SIGMA = 2.0",
     DIAG),
    ("offset_z_without_sqrt_n", "beltid/identify/diagnose.py",
     "z = abs(np.nanmean(rel)) / (np.nanstd(rel, ddof=1) / np.sqrt(len(rel)))",
     "z = abs(np.nanmean(rel)) / np.nanstd(rel, ddof=1)", DIAG),
    ("pair_gain_rule_off", "beltid/identify/diagnose.py",
     ['if pr["explains"] and not (pr["delta_aicc"] - best_member < CLEARLY_BETTER):',
      'if row["explains"] and not (row["delta_aicc"] - best_member < CLEARLY_BETTER):'],
     ['if False and pr["explains"] and not (pr["delta_aicc"] - best_member < CLEARLY_BETTER):',
      'if False and row["explains"] and not (row["delta_aicc"] - best_member < CLEARLY_BETTER):'],
     DIAG),
    ("determined_loosened", "beltid/identify/diagnose.py",
     "(par.std >= abs(par.value) and par.std > 0)", "(par.std >= 3 * abs(par.value) and par.std > 0)",
     DIAG),
    ("clearly_better_threshold", "beltid/identify/diagnose.py", "CLEARLY_BETTER = -4.0",
     "CLEARLY_BETTER = -2.0", DIAG),
    ("longitudinal_aicc_k", "beltid/identify/longitudinal.py", "k = n_params + len(tables)",
     "k = n_params", DIAG),
    ("longitudinal_aicc_correction", "beltid/identify/longitudinal.py",
     'return {"aicc": aicc(m2lnL, n, k), "criterion": "AICc"',
     'return {"aicc": float(m2lnL + 2 * k), "criterion": "AICc"', DIAG),
    ("span_no_parameter_aicc", "beltid/identify/span_ei.py",
     '"aicc": n * np.log(rss / n) + 2 + 4 / max(n - 2, 1)', '"aicc": n * np.log(rss / n) + 2', DIAG),
    # --- survivors named in issue 26: bookkeeping
    ("from_store_whole_belt", "beltid/api.py",
     'cfg["belt"][key] = float(v)', 'cfg["belt"][key] = float(v) * 5', ["tests/cli/test_fit_rayleigh_cli.py"]),
    ("history_config_sha_constant", "beltid/store/hdf5.py",
     '"config_sha256": hashlib.sha256(str(g.attrs.get("config", "")).encode()).hexdigest()',
     '"config_sha256": hashlib.sha256(b"").hexdigest()', ["tests/store/test_safety.py"]),
    ("compare_pairs_by_row", "beltid/report/stored_run.py",
     "residual_b=[float(rb[j]) for _, j in common]", "residual_b=[float(rb[i]) for i, _ in common]",
     COMPARE),
    ("compare_default_pair_ignores_inputs", "beltid/cli/compare.py",
     "and _inputs(a) == _inputs(b)", "", COMPARE),
    ("frf_coherence_weight_exponent", "beltid/identify/frf_fit.py",
     "w = np.sqrt(g / (1.0 - g))", "w = g / (1.0 - g)", ["tests/calibration/test_fit_frf_calibration.py"]),
    ("rayleigh_point_count", "beltid/identify/rayleigh.py",
     "if len(pts) <= n_free:", "if len(pts) < n_free:", ["tests/identify/test_rayleigh.py"]),
    # --- more of the same kind (issue 26)
    ("lsq_unknown_dof", "beltid/identify/lsq.py",
     ["s2 = chi2 / dof if dof > 0 else np.nan", "return chi2 / dof if dof > 0 else np.nan"],
     ["s2 = chi2 / (dof + 1) if dof > 0 else np.nan",
      "return chi2 / (dof + 1) if dof > 0 else np.nan"], CAL_EI),
    ("frf_time_birge_unfloored", "beltid/identify/rayleigh.py",
     "            s2 = max(1.0, s2)\n", "            s2 = s2\n", CAL_RAY),
    ("frf_time_unweighted_residual", "beltid/identify/rayleigh.py",
     "r = (xi - xi_t) * w", "r = (xi - xi_t)", CAL_RAY),
    ("diagnosis_alpha", "beltid/identify/diagnose.py", "ALPHA = 0.01\n", "ALPHA = 0.05\n", DIAG),
    ("frf_weight_median", "beltid/identify/frf_fit.py", "w = w / np.median(w[w > 0])", "w = w",
     ["tests/calibration/test_fit_frf_calibration.py"]),
    ("executor_waits_for_warm_up", "beltid/executor.py", "proc.terminate()", "pass",
     ["tests/identify/test_drive_fit_cli.py"]),
    ("run_id_clock_step_back", "beltid/store/hdf5.py",
     'stamp = max([stamp] + [r.split("-", 1)[0] for r in existing])', "pass",
     ["tests/store/test_safety.py"]),
    ("ancf_bending_EI", "beltid/ancf/element.py",
     'A = np.einsum("eg,ega,egb->eab", self.wL * self.EI[:, None], self.ddN, self.ddN)',
     'A = np.einsum("eg,ega,egb->eab", self.wL * 0.9 * self.EI[:, None], self.ddN, self.ddN)',
     ["tests/ancf/test_drive_exudyn_reference.py"]),
    # --- the reduced FRF sweep (issue 24): each would let a wrong FRF pass as measured
    ("frf_sweep_symmetric_shortcut", "beltid/ancf/frf_reduced.py",
     "        U = np.linalg.solve(W, Fs)",
     "        U = (P.T @ br) / ((P * (Crr @ P)).sum(0) + 2 * lam * (P * (Mr @ P)).sum(0))[:, None]",
     FRF_SWEEP),
    ("frf_sweep_check_wrong_line", "beltid/ancf/frf_reduced.py",
     "errors.append(float((np.abs(Cr @ solved[2] - Hc[j]) / peak).max()))",
     "errors.append(float((np.abs(Cr @ solved[2] - Hc[min(j + 1, wc.size - 1)]) / peak).max()))",
     FRF_SWEEP),
    ("frf_sweep_columns_unscaled", "beltid/ancf/frf_reduced.py",
     "    X = X[:, norms > 0] / norms[norms > 0]", "    X = X[:, norms > 0]", FRF_SWEEP),
    # fit-rayleigh --method frf (issue 24): the expected H1, the cached damping, the stopping rule
    ("frf_route_unsmoothed", "beltid/models/damping_time.py",
     "    H = kernel_average(H[:, :, 0].T, (nu, wk), lines.size)",
     "    H = H[:, :, 0].T.reshape(len(rows), lines.size, nu.size)[..., nu.size // 2]", FRF_ROUTE),
    ("frf_route_beta_on_mass", "beltid/models/damping_time.py",
     "lin0.C + alpha * MB + beta * KM", "lin0.C + alpha * MB + beta * MB", FRF_ROUTE),
    ("gn_reports_untried_step", "beltid/identify/rayleigh.py",
     "    if not ok and evals:", "    if False:", FRF_ROUTE),
    ("gn_jitter_not_in_sigma", "beltid/identify/rayleigh.py",
     "                cov[np.diag_indices_from(cov)] += (spread / np.sqrt(12.0)) ** 2",
     "                pass", FRF_ROUTE),
]

#: mutants in files the lead engineer is rewriting (issue 21): listed in the report, not edited
LEAD_FILES = ("beltid/identify/diagnose.py", "beltid/identify/lsq.py", "beltid/identify/span_ei.py")


def tree_files(root: Path) -> list[str]:
    """Tracked and untracked, not ignored, files of the working tree (as they are on disk)."""
    r = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                       cwd=root, capture_output=True, text=True)
    if r.returncode != 0:  # not a git checkout (e.g. an exported snapshot): every source file
        skip = {".git", "__pycache__", "mutants", ".pytest_cache"}
        out = [str(Path(d, f).relative_to(root)) for d, dirs, files in os.walk(root)
               if not dirs.__setitem__(slice(None), [x for x in dirs if x not in skip])
               for f in files]
    else:
        out = r.stdout.split("\n")
    return [p for p in out if p and (root / p).is_file()]


def copy_tree(root: Path, dest: Path) -> None:
    for p in tree_files(root):
        d = dest / p
        d.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / p, d)


def export_rev(rev: str, dest: Path) -> None:
    """The files of commit ``rev`` (not the working tree) into ``dest``."""
    arch = subprocess.run(["git", "archive", "--format=tar", rev], cwd=ROOT, capture_output=True,
                          check=True).stdout
    subprocess.run(["tar", "-xf", "-", "-C", str(dest)], input=arch, check=True)


def _pytest(work: Path, tests, slow: bool, timeout: float, mid: str):
    env = dict(os.environ, PYTHONPATH=str(work), BELTID_MUTANT=mid)
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "-o", "addopts=", *([] if slow else ["-m", "not slow"]), *tests]
    return subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout)


def baseline(root: Path, mutants, slow: bool, timeout: float) -> dict:
    """Run each mutant's test files on the unmutated tree once: {test file: passes?}. A mutant is
    judged only on test files that pass unmutated (e.g. a working tree in the middle of an edit)."""
    files = sorted({str(Path(t).relative_to(root)) for m in mutants for g in m[4]
                    for t in glob.glob(str(root / g))})
    out = {}
    for f in files:
        r = _pytest(root, [f], slow, timeout, "none")
        out[f] = r.returncode in (0, 5)
        if not out[f]:
            print(f"baseline: {f} fails unmutated; not used", file=sys.stderr, flush=True)
    return out


def run_mutant(mutant, root: Path, slow: bool, timeout: float, usable=None) -> dict:
    mid, path, old, new, globs = mutant
    with tempfile.TemporaryDirectory(prefix=f"mutant-{mid}-") as tmp:
        work = Path(tmp)
        copy_tree(root, work)
        src = (work / path).read_text()
        olds, news = ([old], [new]) if isinstance(old, str) else (old, new)
        hit = [(o, m) for o, m in zip(olds, news) if src.count(o) == 1]
        if not hit:
            return {"id": mid, "status": "stale", "detail": f"original snippet not found once in {path}"}
        (work / path).write_text(src.replace(*hit[0]))
        tests = sorted({t for g in globs for t in glob.glob(str(work / g))})
        if usable is not None:
            tests = [t for t in tests if usable.get(str(Path(t).relative_to(work)), False)]
        if not tests:
            return {"id": mid, "status": "no-tests", "detail": " ".join(globs)}
        t0 = time.perf_counter()
        try:
            r = _pytest(work, [str(Path(t).relative_to(work)) for t in tests], slow, timeout, mid)
        except subprocess.TimeoutExpired:
            return {"id": mid, "status": "timeout", "seconds": timeout}
        dt = time.perf_counter() - t0
        tail = [ln for ln in r.stdout.splitlines() if ln.strip()][-3:]
        if r.returncode == 0:
            status = "survived"
        elif r.returncode == 1:
            status = "killed"
        else:
            status = f"error (pytest exit {r.returncode})"
        failed = [ln.split(" ")[1] for ln in r.stdout.splitlines() if ln.startswith("FAILED ")]
        return {"id": mid, "file": path, "status": status, "seconds": round(dt, 1),
                "killed_by": failed[:1], "tests": [str(Path(t).relative_to(work)) for t in tests],
                "summary": tail[-1] if tail else ""}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="mutant ids to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--slow", action="store_true", help="also run @pytest.mark.slow tests")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per mutant")
    ap.add_argument("--json", help="write the report as JSON to this file")
    ap.add_argument("--rev", help="mutate this commit (git archive) instead of the working tree")
    ap.add_argument("--no-baseline", action="store_true",
                    help="skip the unmutated run that drops test files failing without a mutant")
    ap.add_argument("--exclude", nargs="*", default=[],
                    help="test files not to use (e.g. known to fail unmutated, with --no-baseline)")
    a = ap.parse_args(argv)
    if a.list:
        for m in MUTANTS:
            print(f"{m[0]:24s} {m[1]}")
        return 0
    chosen = [m for m in MUTANTS if not a.only or m[0] in a.only]
    unknown = set(a.only or ()) - {m[0] for m in MUTANTS}
    if unknown:
        print(f"unknown mutant id(s): {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    root = ROOT
    if a.rev:
        snap = tempfile.TemporaryDirectory(prefix="mutants-rev-")
        root = Path(snap.name)
        export_rev(a.rev, root)
    usable = None if a.no_baseline else baseline(root, chosen, a.slow, a.timeout)
    if a.exclude:
        files = {str(Path(t).relative_to(root)) for m in chosen for g in m[4]
                 for t in glob.glob(str(root / g))}
        usable = {f: (usable or {}).get(f, usable is None) and f not in a.exclude for f in files}
    rows = []
    for m in chosen:
        row = run_mutant(m, root, a.slow, a.timeout, usable)
        rows.append(row)
        print(f"{row['id']:24s} {row['status']:10s} {row.get('seconds', '')!s:>7} s  "
              f"{(row.get('killed_by') or [''])[0] or row.get('detail', '')}", flush=True)
    surv = [r["id"] for r in rows if r["status"] != "killed"]
    print(f"\n{len(rows) - len(surv)} of {len(rows)} mutants killed; "
          f"{len(surv)} not killed{': ' + ', '.join(surv) if surv else ''}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0 if not surv else 1


if __name__ == "__main__":
    sys.exit(main())
