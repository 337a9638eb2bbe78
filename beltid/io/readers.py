"""Readers and validators for every input of docs/data.md, returning the typed structures of
:mod:`beltid.io.types`. Every failure names the file, column and row (InputError -> exit 2)."""

from __future__ import annotations

import os

import numpy as np

from beltid.errors import InputError
from beltid.io.csvtable import RawTable, check_increasing, check_magnitude, read_bytes, read_csv
from beltid.io.types import (FRF, DampingTable, DecaySeries, FrequencyTable, ModalTable,
                             TimeSeries)

#: Signals accepted for a belt-weight decay, in order of preference.
DECAY_SIGNALS = ("displacement_m", "velocity_m_s", "acceleration_m_s2")

#: Relative deviation of a sampling interval from the median that counts as jitter (tolerated);
#: an interval longer than (1 + GAP_TOLERANCE) median intervals is a gap (an error).
JITTER_TOLERANCE = 0.05
GAP_TOLERANCE = 0.5

#: Largest magnitude of each quantity that is physically meaningful for a belt test (generous:
#: a belt mode above 1 MHz, a span force above 10 MN, a 1 km specimen are unit or export errors).
#: Beyond it a value is bad input (exit 2 naming file, column and row), never a number the fits
#: overflow on.
PHYSICAL_MAX = {"frequency_Hz": 1e6, "uncertainty_Hz": 1e6, "tension_N": 1e7, "length_m": 1e3,
                "mass_kg": 1e6, "time_s": 1e8, "re": 1e6, "im": 1e6}
#: The same for time-series channels, by the unit suffix of the column name (longest first).
CHANNEL_MAX = (("_m_s2", 1e9, "m/s^2"), ("_m_s", 1e5, "m/s"), ("_N", 1e8, "N"), ("_m", 1e3, "m"))
#: Smallest non-zero magnitude that is physically meaningful (a 1e-300 Hz mode or N force is a
#: unit or export error; the fits would overflow on it). Zero and negative values are checked by
#: each reader's own rule (> 0 or >= 0).
PHYSICAL_MIN = {"frequency_Hz": 1e-6, "tension_N": 1e-6, "length_m": 1e-6, "mass_kg": 1e-9}
_UNITS = {"frequency_Hz": "Hz", "uncertainty_Hz": "Hz", "tension_N": "N", "length_m": "m",
          "mass_kg": "kg", "time_s": "s", "re": "m/N", "im": "m/N"}

#: A force record in which one sample carries more than this share of the force's energy (about
#: its median) is a spike, not an excitation H1/H2 can be averaged from.
SPIKE_SHARE = 0.5


def _in_range(v, tb, col):
    check_magnitude(v, tb, col, PHYSICAL_MAX[col], _UNITS[col])
    low = PHYSICAL_MIN.get(col)
    if low is not None:
        tiny = (np.abs(v) < low) & (v != 0)
        if tiny.any():
            i = int(np.flatnonzero(tiny)[0])
            raise InputError(f"value {v[i]:g} is below the physically meaningful range "
                             f"(|value| >= {low:g} {_UNITS[col]}, or 0 where 0 is allowed)",
                             path=tb.source, column=col, row=int(tb.lines[i]))
    return v


def _channel_in_range(v, tb, col):
    for suffix, limit, unit in CHANNEL_MAX:
        if col.endswith(suffix):
            check_magnitude(v, tb, col, limit, unit)
            break
    return v


def _table(path, table: RawTable | None) -> RawTable:
    return table if table is not None else read_csv(path)


def check_time_axis(t: np.ndarray, table: RawTable, column: str = "time_s"):
    """Strictly increasing, uniformly sampled time axis: jitter below GAP_TOLERANCE is tolerated."""
    if len(t) < 8:
        raise InputError(f"has only {len(t)} samples; a time series needs at least 8",
                         path=table.source, column=column)
    check_magnitude(t, table, column, PHYSICAL_MAX["time_s"], "s")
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
    y = _channel_in_range(tb.numeric(quantity), tb, quantity)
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
        _in_range(cols[c], tb, c)
    _damping_ratio(cols["damping_ratio"], tb, "damping_ratio", zero_ok=False)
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
    _in_range(F, tb, "tension_N")
    _in_range(f, tb, "frequency_Hz")
    _mode_in_range(mode, tb)
    unc = tb.numeric("uncertainty_Hz") if tb.has("uncertainty_Hz") else None
    if unc is not None:
        _nonneg(unc, tb, "uncertainty_Hz")
        _in_range(unc, tb, "uncertainty_Hz")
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
    _in_range(F, tb, "tension_N")
    _mode_in_range(mode, tb)
    _damping_ratio(xi, tb, "damping_ratio", zero_ok=True)
    unc_col = next((c for c in ("uncertainty", "damping_ratio_std") if tb.has(c)), None)
    unc = tb.numeric(unc_col) if unc_col else None
    if unc is not None:
        _nonneg(unc, tb, unc_col)
        check_magnitude(unc, tb, unc_col, 1.0)
    fr = tb.numeric("frequency_Hz") if tb.has("frequency_Hz") else None
    if fr is not None:
        _in_range(fr, tb, "frequency_Hz")
    return DampingTable(F, mode, xi, tb.text("sensor"), unc, fr, tb.source, tb.provenance)


def read_frf(path) -> list[FRF]:
    """FRF table ``frequency_Hz,re,im[,tension_N][,sensor][,coherence][,force_band][,window]``
    (one FRF per (tension, sensor); ``force_band`` 1/0 marks the lines inside the force
    spectrum's band; ``window`` names the Welch analysis window, e.g. ``hann``),
    or a UFF dataset-58 file (``.uff``/``.unv``). Frequencies strictly monotonic within each FRF."""
    if isinstance(path, (str, os.PathLike)) and str(path).lower().endswith((".uff", ".unv")):
        from beltid.io.uff import read_uff  # pyuff only when a UFF file is given

        return read_uff(path)
    tb = read_csv(path)
    f = _in_range(tb.numeric("frequency_Hz"), tb, "frequency_Hz")
    re, im = _in_range(tb.numeric("re"), tb, "re"), _in_range(tb.numeric("im"), tb, "im")
    F = tb.numeric("tension_N") if tb.has("tension_N") else None
    if F is not None:
        _positive(F, tb, "tension_N")
        _in_range(F, tb, "tension_N")
    sensor = tb.text("sensor")
    coh = tb.numeric("coherence") if tb.has("coherence") else None
    if coh is not None:
        bad = ~((coh >= 0) & (coh <= 1 + 1e-9))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"value {coh[i]:g} is not a coherence (0...1)", path=tb.source,
                             column="coherence", row=int(tb.lines[i]))
    fband = tb.numeric("force_band") if tb.has("force_band") else None
    if fband is not None:
        bad = ~np.isin(fband, (0.0, 1.0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"value {fband[i]:g} is not 0 or 1 (1: inside the force spectrum's "
                             "band)", path=tb.source, column="force_band", row=int(tb.lines[i]))
    window = tb.text("window") if tb.has("window") else None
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
        band = None
        if fband is not None:
            inside = fk[fband[rows] > 0.5]
            band = (float(inside.min()), float(inside.max())) if inside.size else (0.0, 0.0)
        win = None
        if window is not None:
            names = {str(window[i]).strip().lower() for i in rows} - {"", "nan", "none"}
            if len(names) > 1:
                raise InputError(f"one FRF has several windows {sorted(names)}", path=tb.source,
                                 column="window", row=int(tb.lines[rows[0]]))
            win = names.pop() if names else None
        out.append(FRF(fk, re[rows] + 1j * im[rows], kind, None if k[0] is None else float(k[0]),
                       k[1], None if coh is None else coh[rows], tb.source, tb.provenance,
                       force_band_Hz=band, window=win))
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
            channels[c] = _channel_in_range(tb.numeric(c), tb, c)
    for c in required:
        if c != "time_s" and c not in channels:
            tb.numeric(c)  # raises the missing-column error
    if "force_N" in required and "force_N" in channels:
        _check_force(channels["force_N"], tb)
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


def _check_force(f, tb, col="force_N"):
    """An excitation H1/H2 can be estimated from: not zero throughout, not one spike (a single
    sample carrying more than SPIKE_SHARE of the energy about the median)."""
    d = f - np.median(f)
    peak = float(np.max(np.abs(d)))
    if peak == 0.0:
        raise InputError("force is constant throughout the record: no excitation to estimate an "
                         "FRF from", path=tb.source, column=col)
    e = (d / peak) ** 2
    i = int(np.argmax(e))
    share = float(e[i] / e.sum())
    if share > SPIKE_SHARE:
        raise InputError(f"force is dominated by one sample ({f[i]:g} N carries {100 * share:.0f} % "
                         "of the force's energy): a spike, not an excitation an FRF can be averaged "
                         "from", path=tb.source, column=col, row=int(tb.lines[i]))


def _damping_ratio(v, tb, col, zero_ok):
    """A damping ratio of an underdamped mode: in (0, 1) (``zero_ok``: [0, 1))."""
    bad = ~(((v >= 0) if zero_ok else (v > 0)) & (v < 1))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        rng = "[0, 1)" if zero_ok else "(0, 1)"
        raise InputError(f"value {v[i]:g} is not the damping ratio of a vibrating mode (must be in "
                         f"{rng})", path=tb.source, column=col, row=int(tb.lines[i]))


def _mode_in_range(mode, tb, col="mode", limit=1000):
    bad = mode > limit
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"mode number {mode[i]} is beyond {limit}", path=tb.source, column=col,
                         row=int(tb.lines[i]))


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
