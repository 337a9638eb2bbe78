"""Readers and validators for every input of docs/data.md, returning the typed structures of
:mod:`beltid.io.types`. Every failure names the file, column and row (InputError -> exit 2)."""

from __future__ import annotations

import os

import numpy as np

from beltid.errors import InputError
from beltid.io.csvtable import RawTable, check_increasing, read_bytes, read_csv
from beltid.io.types import (FRF, DampingTable, DecaySeries, FrequencyTable, ModalTable,
                             TimeSeries)

#: Signals accepted for a belt-weight decay, in order of preference.
DECAY_SIGNALS = ("displacement_m", "velocity_m_s", "acceleration_m_s2")

#: Relative deviation of a sampling interval from the median that counts as jitter (tolerated);
#: an interval longer than (1 + GAP_TOLERANCE) median intervals is a gap (an error).
JITTER_TOLERANCE = 0.05
GAP_TOLERANCE = 0.5


def _table(path, table: RawTable | None) -> RawTable:
    return table if table is not None else read_csv(path)


def check_time_axis(t: np.ndarray, table: RawTable, column: str = "time_s"):
    """Strictly increasing, uniformly sampled time axis: jitter below GAP_TOLERANCE is tolerated."""
    if len(t) < 8:
        raise InputError(f"has only {len(t)} samples; a time series needs at least 8",
                         path=table.source, column=column)
    check_increasing(t, table, column)
    dt = np.diff(t)
    med = float(np.median(dt))
    bad = np.abs(dt - med) > GAP_TOLERANCE * med
    if bad.any():
        i = int(np.flatnonzero(bad)[0]) + 1
        kind = "a gap" if dt[i - 1] > med else "an irregular step"
        raise InputError(f"sampling is not uniform: {kind} of {dt[i - 1]:.6g} s where the median "
                         f"step is {med:.6g} s", path=table.source, column=column,
                         row=int(table.lines[i]))


def sampling_jitter(t: np.ndarray) -> float:
    """Largest relative deviation of a sampling step from the median step."""
    dt = np.diff(t)
    med = float(np.median(dt))
    return float(np.max(np.abs(dt - med)) / med)


def read_decay(path, *, length_m=None, mass_kg=None, ribs=None, table=None) -> DecaySeries:
    """Belt-weight free decay (docs/data.md §1): ``time_s`` + displacement/velocity/acceleration."""
    tb = _table(path, table)
    t = tb.numeric("time_s")
    quantity = next((c for c in DECAY_SIGNALS if tb.has(c)), None)
    if quantity is None:
        raise InputError("required column is missing: one of " + ", ".join(DECAY_SIGNALS)
                         + f" (columns present: {', '.join(tb.columns)})", path=tb.source,
                         column=DECAY_SIGNALS[0])
    y = tb.numeric(quantity)
    check_time_axis(t, tb)
    if np.ptp(y) == 0:
        raise InputError("signal is constant: no decay to fit", path=tb.source, column=quantity)
    return DecaySeries(t, y, quantity, tb.source, tb.provenance, length_m, mass_kg, ribs)


def read_modal(path, table=None) -> ModalTable:
    """Belt-weight modal table: ``length_m,mass_kg,frequency_Hz,damping_ratio[,ribs]``."""
    tb = _table(path, table)
    cols = {c: tb.numeric(c) for c in ("length_m", "mass_kg", "frequency_Hz", "damping_ratio")}
    for c in ("length_m", "mass_kg", "frequency_Hz"):
        _positive(cols[c], tb, c)
    _nonneg(cols["damping_ratio"], tb, "damping_ratio")
    ribs = tb.numeric("ribs", integer=True) if tb.has("ribs") else None
    if ribs is not None:
        _positive(ribs, tb, "ribs")
    return ModalTable(cols["length_m"], cols["mass_kg"], cols["frequency_Hz"],
                      cols["damping_ratio"], ribs, tb.source, tb.provenance)


def read_frequencies(path, table=None) -> FrequencyTable:
    """Span natural frequencies: ``tension_N,mode,frequency_Hz[,sensor][,uncertainty_Hz]``.

    Also reads the CSV of ``beltid circle-fit`` and ``beltid frequencies`` (extra columns ignored).
    """
    tb = _table(path, table)
    F = tb.numeric("tension_N")
    mode = tb.numeric("mode", integer=True)
    f = tb.numeric("frequency_Hz")
    _positive(F, tb, "tension_N")
    _positive(mode, tb, "mode")
    _positive(f, tb, "frequency_Hz")
    unc = tb.numeric("uncertainty_Hz") if tb.has("uncertainty_Hz") else None
    if unc is not None:
        _nonneg(unc, tb, "uncertainty_Hz")
    return FrequencyTable(F, mode, f, tb.text("sensor"), unc, tb.source, tb.provenance)


def read_damping(path, table=None) -> DampingTable:
    """Modal damping ratios: ``tension_N,mode,damping_ratio[,sensor][,uncertainty]``.

    ``damping_ratio_std`` (as written by ``beltid circle-fit``) is read as the uncertainty.
    """
    tb = _table(path, table)
    F = tb.numeric("tension_N")
    mode = tb.numeric("mode", integer=True)
    xi = tb.numeric("damping_ratio")
    _positive(F, tb, "tension_N")
    _positive(mode, tb, "mode")
    _nonneg(xi, tb, "damping_ratio")
    unc_col = next((c for c in ("uncertainty", "damping_ratio_std") if tb.has(c)), None)
    unc = tb.numeric(unc_col) if unc_col else None
    fr = tb.numeric("frequency_Hz") if tb.has("frequency_Hz") else None
    return DampingTable(F, mode, xi, tb.text("sensor"), unc, fr, tb.source, tb.provenance)


def read_frf(path) -> list[FRF]:
    """FRF table ``frequency_Hz,re,im[,tension_N][,sensor]`` (one FRF per (tension, sensor)),
    or a UFF dataset-58 file (``.uff``/``.unv``). Frequencies strictly monotonic within each FRF."""
    if isinstance(path, (str, os.PathLike)) and str(path).lower().endswith((".uff", ".unv")):
        from beltid.io.uff import read_uff  # pyuff only when a UFF file is given

        return read_uff(path)
    tb = read_csv(path)
    f = tb.numeric("frequency_Hz")
    re, im = tb.numeric("re"), tb.numeric("im")
    F = tb.numeric("tension_N") if tb.has("tension_N") else None
    sensor = tb.text("sensor")
    coh = tb.numeric("coherence") if tb.has("coherence") else None
    kind = "receptance"
    keys = list(zip(F if F is not None else [None] * len(f),
                    sensor if sensor is not None else [None] * len(f)))
    out = []
    seen = []
    for k in keys:
        if k not in seen:
            seen.append(k)
    for k in seen:
        rows = np.array([i for i, kk in enumerate(keys) if kk == k])
        fk = f[rows]
        if len(fk) > 1 and fk[1] < fk[0]:
            check_increasing(-fk, tb, "frequency_Hz", rows)
        else:
            check_increasing(fk, tb, "frequency_Hz", rows)
        _nonneg(fk, tb, "frequency_Hz")
        out.append(FRF(fk, re[rows] + 1j * im[rows], kind, None if k[0] is None else float(k[0]),
                       k[1], None if coh is None else coh[rows], tb.source, tb.provenance))
    return out


def read_timeseries(path, *, required=("time_s",), tension_N=None, table=None,
                    need_sensors=True) -> TimeSeries:
    """Time series: ``time_s`` plus channels; ``disp_<sensor>_m`` columns are the sensors.

    Every column other than ``time_s`` that is numeric becomes a channel; a required column that
    is missing, a NaN or a non-uniform time axis is an InputError.
    """
    tb = _table(path, table)
    t = tb.numeric("time_s")
    check_time_axis(t, tb)
    channels = {}
    for c in tb.columns:
        if c == "time_s":
            continue
        if c in required or c.startswith("disp_") or c.endswith(("_N", "_m", "_m_s", "_m_s2")):
            channels[c] = tb.numeric(c)
    for c in required:
        if c != "time_s" and c not in channels:
            tb.numeric(c)  # raises the missing-column error
    ts = TimeSeries(t, channels, tb.source, tb.provenance, tension_N)
    if need_sensors and not ts.sensors():
        raise InputError("no response column named disp_<sensor>_m (e.g. disp_mid_m); columns "
                         f"present: {', '.join(tb.columns)}", path=tb.source, column="disp_<sensor>_m")
    return ts


def read_force_response(path, *, tension_N=None) -> TimeSeries:
    """Force/response records ``time_s,force_N,disp_<sensor>_m...`` (docs/data.md §3)."""
    return read_timeseries(path, required=("time_s", "force_N"), tension_N=tension_N)


def detect_kind(table: RawTable) -> str:
    """Which docs/data.md input a CSV is, from its header: 'modal', 'decay', 'frequencies', 'damping',
    'frf', 'force-response', 'span-response' or 'unknown'."""
    c = set(table.columns)
    if {"length_m", "mass_kg", "frequency_Hz", "damping_ratio"} <= c:
        return "modal"
    if "time_s" in c and c & set(DECAY_SIGNALS):
        return "decay"
    if {"frequency_Hz", "re", "im"} <= c:
        return "frf"
    if "time_s" in c and "force_N" in c:
        return "force-response"
    if "time_s" in c and any(x.startswith("disp_") for x in c):
        return "span-response"
    if {"tension_N", "mode", "frequency_Hz"} <= c:
        return "frequencies"
    if {"tension_N", "mode", "damping_ratio"} <= c:
        return "damping"
    return "unknown"


def _positive(v, tb, col):
    bad = ~(v > 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"value {v[i]:g} must be positive", path=tb.source, column=col,
                         row=int(tb.lines[i]))


def _nonneg(v, tb, col):
    bad = v < 0
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"value {v[i]:g} must not be negative", path=tb.source, column=col,
                         row=int(tb.lines[i]))


__all__ = ["read_decay", "read_modal", "read_frequencies", "read_damping", "read_frf",
           "read_timeseries", "read_force_response", "detect_kind", "read_csv", "read_bytes",
           "check_time_axis", "sampling_jitter"]
