"""Physical mode numbers for the peaks of span records (docs/model.md §4.2, §4.3).

A peak is numbered by the mode it is, never by its rank among the peaks that happened to be
found: a mode missing from a record (a node at the sensor, a peak skipped) leaves a gap in the
numbers, never a shift, and the same frequency gets the same number at every sensor of a record.

The peaks of all sensors (all FRFs) of one record are first pooled: peaks closer than
max(resolution, 4 sigma_combined) are one mode (single-linkage clusters of the sorted
frequencies). Each cluster is then numbered by one of three rules:

``model``
    the mode k of the model's predicted natural frequencies f_1 < f_2 < ... (given by the caller,
    e.g. from the config's span model; this module knows no model) nearest to the cluster, when
    it lies within :data:`MODEL_MARGIN` (10 %) of f_k. A cluster farther from every predicted
    mode gets no number (0) and a warning: the config does not describe the record (tension, EI,
    transducer mass?) or the peak is not a span mode.
``harmonic``
    the harmonic order of a string-like span, f_k^2 = a k^2 + b k^4 (equation (11): a string
    stiffened by EI, b >= 0). The lowest cluster is taken as mode j (the smallest j = 1, 2 for
    which what follows works); every higher cluster gets the order k whose frequency, predicted
    by the law fitted to the clusters numbered so far, is nearest, and must lie within
    :data:`HARMONIC_TOLERANCE` (0.15) of the spacing between orders, |f/f_k - 1| <
    0.15/k; a cluster at no order is left out (0, with a warning) and the numbers above it are
    kept, so a spurious peak between two modes shifts nothing; at least 2/3 of the clusters
    must be numbered (:data:`HARMONIC_SHARE`). Without a model a record whose lowest visible mode is 2 while mode 3 is missing too
    cannot be told from one starting at mode 1: give a config for model numbering.
``rank``
    1, 2, 3 ... in frequency order, which shifts every number above a missing mode: used only
    when asked for, or when harmonic numbering fails, with a warning that says so.
"""

from __future__ import annotations

import numpy as np

#: A cluster is mode k of the model when it lies within this fraction of the predicted f_k.
MODEL_MARGIN = 0.10
#: Harmonic numbering: |f / f_k - 1| must stay below this fraction of 1/k (the relative spacing
#: of neighbouring orders), i.e. within a quarter of the way to the next order.
HARMONIC_TOLERANCE = 0.15
#: Lowest order tried for the lowest cluster in harmonic numbering.
MAX_LOWEST_ORDER = 2
#: Harmonic numbering: at least this share of the clusters must lie at an order (the others are
#: left out, each with a warning), else the peaks are no harmonic series.
HARMONIC_SHARE = 2.0 / 3.0
NUMBERINGS = ("model", "harmonic", "rank")
#: Peaks of two channels are one mode within 4 sigma, at most this fraction of the frequency.
MERGE_FRACTION = 0.01


def cluster_peaks(freqs, stds=None, resolution_Hz: float = 0.0):
    """Pool peak frequencies of several channels (a list of arrays, Hz) into modes.

    Peaks closer than max(``resolution_Hz``, 4 sigma_combined) are one cluster. Returns (cluster
    index per channel as a list of int arrays, cluster centres in Hz ascending)."""
    freqs = [np.asarray(f, dtype=float).ravel() for f in freqs]
    if stds is None:
        stds = [np.zeros_like(f) for f in freqs]
    allf = np.concatenate(freqs) if freqs else np.empty(0)
    if allf.size == 0:
        return [np.empty(0, int) for _ in freqs], np.empty(0)
    alls = np.nan_to_num(np.concatenate([np.asarray(s, float).ravel() for s in stds]),
                         nan=0.0, posinf=0.0)
    order = np.argsort(allf)
    fs_sorted, ss = allf[order], alls[order]
    # 4 sigma, but never more than MERGE_FRACTION of the frequency: a badly determined peak
    # (a circle fit of noise, sigma of tens of Hz) must not swallow its neighbours
    sig = np.minimum(4.0 * np.hypot(ss[1:], ss[:-1]), MERGE_FRACTION * fs_sorted[1:])
    tol = np.maximum(float(resolution_Hz), sig)
    cid_sorted = np.r_[0, np.cumsum(np.diff(fs_sorted) > tol)]
    cid = np.empty_like(cid_sorted)
    cid[order] = cid_sorted
    n_cl = int(cid_sorted[-1]) + 1
    centres = np.bincount(cid_sorted, weights=fs_sorted, minlength=n_cl) / np.bincount(
        cid_sorted, minlength=n_cl)
    out, i = [], 0
    for f in freqs:
        out.append(cid[i:i + f.size])
        i += f.size
    return out, centres


def number_by_model(centres, predicted_Hz, margin: float = MODEL_MARGIN):
    """Mode numbers (1-based; 0 = none) of cluster ``centres`` (Hz) by the nearest of the
    model's ``predicted_Hz`` (f_1, f_2, ... ascending) within ``margin``; two clusters on one
    mode: the nearer keeps it. Returns (numbers, warnings)."""
    fc = np.asarray(centres, dtype=float)
    fp = np.asarray(predicted_Hz, dtype=float)
    if fc.size == 0:
        return np.zeros(0, int), []
    if fp.size == 0:
        return np.zeros(fc.size, int), ["the model predicts no mode in the band"]
    rel = np.abs(fc[:, None] / fp[None, :] - 1.0)
    k = np.argmin(rel, axis=1)
    best = rel[np.arange(fc.size), k]
    modes = np.where(best <= margin, k + 1, 0)
    warns = []
    for m in np.unique(modes[modes > 0]):
        sel = np.flatnonzero(modes == m)
        if sel.size > 1:
            keep = sel[np.argmin(best[sel])]
            for j in sel[sel != keep]:
                modes[j] = 0
                warns.append(f"the peak at {fc[j]:.4g} Hz and the one at {fc[keep]:.4g} Hz are "
                             f"both nearest to the model's mode {m} ({fp[m - 1]:.4g} Hz); "
                             f"{fc[keep]:.4g} Hz keeps it, {fc[j]:.4g} Hz is not reported")
    for j in np.flatnonzero(modes == 0):
        if any(f"the peak at {fc[j]:.4g} Hz" in w for w in warns):
            continue
        warns.append(f"the peak at {fc[j]:.4g} Hz is {100 * best[j]:.0f} % from the model's "
                     f"nearest mode ({k[j] + 1}, {fp[k[j]]:.4g} Hz), more than the "
                     f"{100 * margin:.0f} % a mode number needs: not reported (does the config "
                     "describe the record: tension, EI, transducer mass? Or use --numbering "
                     "harmonic)")
    return modes.astype(int), warns


def _law_fit(k, f):
    """a, b >= 0 of f^2 = a k^2 + b k^4 (a string stiffened by EI, equation (11)) by least
    squares on f^2; b = 0 from a single point."""
    k = np.asarray(k, float)
    y = np.asarray(f, float) ** 2
    if k.size < 2:
        return float(y[0] / k[0] ** 2), 0.0
    X = np.column_stack([k**2, k**4])
    (a, b), *_ = np.linalg.lstsq(X, y, rcond=None)
    if b < 0 or a <= 0:
        a, b = float(np.sum(k**2 * y) / np.sum(k**4)), 0.0
    return float(a), float(b)


def number_by_harmonic(centres, tolerance: float = HARMONIC_TOLERANCE):
    """Harmonic orders (module docstring) of cluster ``centres`` (Hz, ascending), 0 for a cluster
    that lies at no order, or None when no lowest order 1..:data:`MAX_LOWEST_ORDER` numbers
    enough of them.

    A base cluster is mode j; each higher one, in turn, gets the nearest order above the last one
    numbered, predicted by the law fitted to the clusters numbered so far, when it lies within
    ``tolerance`` of the spacing, and 0 otherwise: a peak that is no span mode (a noise peak that
    passed the detection threshold, a rig resonance) is left out and does not shift the numbers
    of those above it. Every base cluster and j = 1..:data:`MAX_LOWEST_ORDER` is tried; the
    numbering kept is the one with the most clusters numbered less those left out (twice those
    below the base: the lowest peak is the likelier mode) less the orders missing below the
    highest (a gap), the first (lowest base, smaller j) on a tie: so
    45, 67.6, 89, 137 Hz are modes 1, -, 2, 3 and not 2, 3, 4, 6, and 90, 135, 180 Hz are 2, 3,
    4 and not 1, -, 2. At least 2 and at least :data:`HARMONIC_SHARE` of the clusters must be
    numbered, else there is no harmonic series (None)."""
    fc = np.sort(np.asarray(centres, dtype=float))
    if fc.size == 0:
        return np.zeros(0, int)
    best, best_score = None, -np.inf
    for base in range(fc.size):          # a handful of clusters
        for j in range(1, MAX_LOWEST_ORDER + 1):
            ks, placed = [j], [base]
            for i in range(base + 1, fc.size):
                a, b = _law_fit(ks, fc[placed])
                cand = np.arange(ks[-1] + 1, ks[-1] + 1 + max(8, 2 * ks[-1]))
                pred = np.sqrt(a * cand**2 + b * cand**4)
                c = int(np.argmin(np.abs(fc[i] / pred - 1.0)))
                if abs(fc[i] / pred[c] - 1.0) < tolerance / cand[c]:
                    ks.append(int(cand[c]))
                    placed.append(i)
            skipped = fc.size - len(placed) + base      # those below the base count twice
            gaps = ks[-1] - len(ks)
            score = len(placed) - skipped - gaps
            if score > best_score:
                best_score = score
                best = np.zeros(fc.size, int)
                best[placed] = ks
    n_ok = int(np.sum(best > 0))
    if fc.size > 1 and (n_ok < 2 or n_ok < HARMONIC_SHARE * fc.size):
        return None
    return best


def number_modes(freqs, stds=None, *, resolution_Hz: float = 0.0, numbering: str = "harmonic",
                 predicted_Hz=None):
    """Mode numbers of the peaks of one record's channels (module docstring).

    ``freqs``: one array of peak frequencies (Hz) per channel (sensor or FRF), ``stds`` their
    1-sigma; ``numbering``: ``model`` (needs ``predicted_Hz``, the model's f_1, f_2, ... in Hz),
    ``harmonic`` or ``rank``. Returns (numbers per channel, 0 = not numbered; the rule used;
    warnings)."""
    if numbering not in NUMBERINGS:
        raise ValueError(f"numbering must be one of {', '.join(NUMBERINGS)}, not {numbering!r}")
    cids, fc = cluster_peaks(freqs, stds, resolution_Hz)
    warns: list = []
    used = numbering
    if fc.size == 0:
        return [np.empty(0, int) for _ in freqs], used, warns
    if numbering == "model":
        if predicted_Hz is None:
            raise ValueError("model numbering needs the predicted frequencies")
        of_cluster, w = number_by_model(fc, predicted_Hz)
        warns += w
    elif numbering == "harmonic":
        of_cluster = number_by_harmonic(fc)
        if of_cluster is None:
            used = "rank"
            of_cluster = np.arange(1, fc.size + 1)
            warns.append("harmonic numbering not possible (the peaks at "
                         + ", ".join(f"{v:.4g}" for v in fc) + " Hz are no harmonic series "
                         f"within {HARMONIC_TOLERANCE:g} of the spacing of the orders): modes "
                         "numbered by RANK in frequency, which shifts every number above a "
                         "missing mode; give a config (model numbering) to number them by physics")
    else:
        of_cluster = np.arange(1, fc.size + 1)
        warns.append("modes numbered by rank in frequency (--numbering rank): a missing mode "
                     "shifts every number above it")
    if used == "harmonic":
        for j in np.flatnonzero(of_cluster == 0):
            warns.append(f"the peak at {fc[j]:.4g} Hz lies at no harmonic order of the others "
                         f"(within {HARMONIC_TOLERANCE:g} of the spacing of the orders): not "
                         "reported and the numbers of the others kept (a noise peak or no span "
                         "mode? give a config for model numbering, or --numbering rank)")
    if used != "rank":
        missing = sorted(set(range(1, int(of_cluster.max(initial=0)) + 1))
                         - set(of_cluster.tolist()))
        if missing:
            warns.append(f"{used} numbering: no peak for mode(s) "
                         + ", ".join(map(str, missing)) + " (a gap, the numbers above are kept)")
    out = []
    for f, c in zip(freqs, cids):
        m = of_cluster[c].copy()
        # two peaks of one channel in one cluster: the one nearer the centre keeps the number
        for k in np.unique(m[m > 0]):
            sel = np.flatnonzero(m == k)
            if sel.size > 1:
                keep = sel[np.argmin(np.abs(np.asarray(f)[sel] - fc[c[sel[0]]]))]
                for j in sel[sel != keep]:
                    m[j] = 0
                    warns.append(f"the peaks at {f[j]:.4g} and {f[keep]:.4g} Hz of one channel "
                                 f"both fall on mode {k}: {f[j]:.4g} Hz is not reported")
        out.append(m)
    return out, used, warns


def label_contradictions(frequency_Hz, mode, predicted, margin: float = MODEL_MARGIN):
    """Rows whose ``mode`` label contradicts the model: the measured frequency is more than
    ``margin`` from the model's frequency of that mode. ``predicted``: per row the model's
    f_1, f_2, ... (Hz, a list of arrays). Returns a list of (row index, measured, labelled mode,
    model's frequency of it, nearest model mode, its frequency)."""
    out = []
    for i, (f, m, fp) in enumerate(zip(np.asarray(frequency_Hz, float), np.asarray(mode, int),
                                       predicted)):
        fp = np.asarray(fp, float)
        if not (np.isfinite(f) and m >= 1) or fp.size < m:
            continue
        if abs(f / fp[m - 1] - 1.0) > margin:
            j = int(np.argmin(np.abs(f / fp - 1.0)))
            out.append((i, float(f), int(m), float(fp[m - 1]), j + 1, float(fp[j])))
    return out


__all__ = ["MODEL_MARGIN", "HARMONIC_TOLERANCE", "NUMBERINGS", "cluster_peaks",
           "number_by_model", "number_by_harmonic", "number_modes", "label_contradictions"]
