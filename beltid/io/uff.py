"""Universal File Format dataset 58 (function at nodal DOF) -> :class:`~beltid.io.types.FRF` (docs/data.md §3).

Reads ASCII and binary (58b) files through ``pyuff``. Every dataset 58 of function type 4 (frequency
response function) becomes one FRF. Its kind comes from the ordinate's specific data type (record 9):
8 displacement -> receptance (m/N), 11 velocity -> mobility (m/s/N), 12 acceleration -> accelerance
(m/s^2/N), with the excitation force (13) as the denominator (record 10). Inverse FRFs written with
force as the numerator (dynamic stiffness, impedance, apparent mass) are inverted. Non-SI ordinate
units named in the units label (mm, um, in, g; kN, lbf) are converted to SI.

Coherence datasets (function type 6) with the same response/reference DOF are attached to their FRF.
Tension and sensor come from the ID lines where they say so (``tension_N=396``, ``tension 396 N``,
``396 N``; ``sensor=quarter``), else the sensor is the response entity name or node/direction.

:func:`write_uff` writes FRFs back the same way (used for conversion and for round-trip tests).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from beltid.errors import InputError
from beltid.io.types import FRF

#: Record 9/10 specific data types (UFF 58) of the quantities an FRF relates.
_DISPLACEMENT, _VELOCITY, _ACCELERATION, _FORCE = 8, 11, 12, 13
_KIND_OF_TYPE = {_DISPLACEMENT: "receptance", _VELOCITY: "mobility", _ACCELERATION: "accelerance"}
_TYPE_OF_KIND = {v: k for k, v in _KIND_OF_TYPE.items()}
_UNITS_OF_KIND = {"receptance": "m/N", "mobility": "m/s/N", "accelerance": "m/s^2/N"}
_FUNC_FRF, _FUNC_COHERENCE = 4, 6
_DIRECTIONS = {1: "+X", -1: "-X", 2: "+Y", -2: "-Y", 3: "+Z", -3: "-Z", 4: "+RX", -4: "-RX",
               5: "+RY", -5: "-RY", 6: "+RZ", -6: "-RZ"}

#: Numerator (response) length units and denominator (force) units -> SI factor.
_LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "micron": 1e-6, "cm": 1e-2,
                 "in": 0.0254, "ft": 0.3048}
_G = 9.80665
_FORCE_UNITS = {"n": 1.0, "kn": 1e3, "lbf": 4.4482216152605, "lb": 4.4482216152605}

_NUM = r"([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)"
_TENSION_PATTERNS = (
    re.compile(r"tension_N\s*[=:]\s*" + _NUM, re.I),
    re.compile(r"tension\s*[=:]?\s*" + _NUM + r"\s*N?\b", re.I),
    re.compile(r"\bF\s*=\s*" + _NUM + r"\s*N\b"),
    re.compile(r"(?<![\w.])" + _NUM + r"\s?N\b"),
)
_SENSOR_PATTERN = re.compile(r"sensor\s*[=:]\s*([\w.+-]+)", re.I)


def _id_lines(dset) -> list[str]:
    return [str(dset.get(k, "") or "").strip() for k in ("id1", "id2", "id3", "id4", "id5")]


def _tension_from_ids(lines) -> float | None:
    text = " | ".join(s for s in lines if s and s.upper() != "NONE")
    for pat in _TENSION_PATTERNS:
        m = pat.search(text)
        if m:
            return float(m.group(1))
    return None


def _sensor_from(dset, lines) -> str:
    text = " | ".join(s for s in lines if s and s.upper() != "NONE")
    m = _SENSOR_PATTERN.search(text)
    if m:
        return m.group(1)
    name = str(dset.get("rsp_ent_name", "") or "").strip()
    if name and name.upper() != "NONE":
        return name
    node = dset.get("rsp_node", 0)
    return f"node{int(node)}{_DIRECTIONS.get(int(dset.get('rsp_dir', 0) or 0), '')}"


def _units_factor(label: str) -> tuple[float, str | None]:
    """SI factor of an ordinate units label such as 'mm/N', 'g/N', '(m/s^2)/N', 'm/s/lbf'.

    Returns (factor, kind-hint or None). Unknown or empty labels -> (1, None): SI is assumed.
    """
    s = str(label or "").strip().lower().replace(" ", "").replace("(", "").replace(")", "")
    if not s or s == "none":
        return 1.0, None
    parts = [p for p in s.split("/") if p]
    if len(parts) < 2:
        return 1.0, None
    num, den = parts[0], parts[-1]
    middle = parts[1:-1]
    fac = 1.0
    hint = None
    if num == "g":
        fac, hint = _G, "accelerance"
    elif num in _LENGTH_UNITS:
        fac = _LENGTH_UNITS[num]
        if not middle:
            hint = "receptance"
        elif middle in (["s"],):
            hint = "mobility"
        elif middle in (["s^2"], ["s2"], ["s**2"], ["s", "s"]):
            hint = "accelerance"
    else:
        return 1.0, None
    if den in _FORCE_UNITS:
        fac /= _FORCE_UNITS[den]
    else:
        return 1.0, None
    return fac, hint


def _dof_key(d):
    return (int(d.get("rsp_node", 0) or 0), int(d.get("rsp_dir", 0) or 0),
            int(d.get("ref_node", 0) or 0), int(d.get("ref_dir", 0) or 0))


def read_uff(path, *, kind: str | None = None) -> list[FRF]:
    """Every FRF (dataset 58, function type 4) of the UFF file ``path``, ASCII or binary.

    ``kind`` ('receptance' | 'mobility' | 'accelerance') is used only when the file does not say
    what the ordinate is (record 9 type 0/1 and no recognisable units label); without it such an
    FRF is read as receptance with a :class:`UserWarning`. Raises InputError naming the file when
    it does not exist, cannot be parsed, or holds no dataset-58 FRF.
    """
    import pyuff

    src = str(path)
    p = Path(path)
    if not p.exists():
        raise InputError("file does not exist", path=src)
    if p.is_dir():
        raise InputError("is a directory, expected a UFF file", path=src)
    try:
        uff = pyuff.UFF(src)
        types = np.asarray(uff.get_set_types(), dtype=int)
    except Exception as exc:  # pyuff raises bare Exception
        raise InputError(f"cannot be read as a Universal File ({exc})", path=src) from exc
    if types.size == 0:
        raise InputError("is not a Universal File: no dataset delimited by '    -1' lines",
                         path=src)
    idx58 = [int(i) for i in np.flatnonzero(types == 58)]
    if not idx58:
        found = ", ".join(str(t) for t in sorted(set(types.tolist())))
        raise InputError(f"holds no dataset 58 (function at nodal DOF); dataset types found: "
                         f"{found}", path=src)
    dsets = []
    for i in idx58:
        try:
            d = uff.read_sets(i)
        except Exception as exc:
            raise InputError(f"dataset 58 number {i + 1} in the file cannot be parsed ({exc}); "
                             "for binary files from some vendors pyuff.fix_58b() may repair it",
                             path=src) from exc
        dsets.append((i, d))
    frf_sets = [(i, d) for i, d in dsets if int(d.get("func_type", -1)) == _FUNC_FRF]
    if not frf_sets:
        fts = sorted({int(d.get("func_type", -1)) for _, d in dsets})
        raise InputError("holds no FRF: no dataset 58 of function type 4 (function types "
                         f"found: {', '.join(map(str, fts))})", path=src)
    coherences = {}
    for _, d in dsets:
        if int(d.get("func_type", -1)) == _FUNC_COHERENCE:
            coherences[_dof_key(d)] = (np.asarray(d["x"], float), np.real(np.asarray(d["data"])))
    sha = _sha256(p)
    out = []
    for i, d in frf_sets:
        out.append(_frf_of(d, i, src, kind, coherences, sha))
    return out


def _sha256(p: Path) -> str:
    import hashlib

    return hashlib.sha256(p.read_bytes()).hexdigest()


def _frf_of(d, i, src, kind_default, coherences, sha) -> FRF:
    where = f"dataset 58 number {i + 1}"
    x = np.asarray(d.get("x", []), dtype=float)
    h = np.asarray(d.get("data", []))
    if x.size < 2 or h.size != x.size:
        raise InputError(f"{where}: has {h.size} values and {x.size} frequencies", path=src)
    if not np.iscomplexobj(h):
        raise InputError(f"{where}: FRF ordinate is real, a complex FRF is needed", path=src)
    h = h.astype(complex)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(h))):
        bad = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(h)))[0])
        raise InputError(f"{where}: value number {bad + 1} is not finite", path=src)
    dx = np.diff(x)
    if not (np.all(dx > 0) or np.all(dx < 0)):
        bad = int(np.flatnonzero(dx <= 0)[0]) + 1 if np.any(dx > 0) else 1
        raise InputError(f"{where}: frequencies are not strictly monotonic (value number "
                         f"{bad + 1})", path=src)
    if np.any(x < 0):
        raise InputError(f"{where}: negative frequency {x.min():g} Hz", path=src)
    num = int(d.get("ordinate_spec_data_type", 0) or 0)
    den = int(d.get("orddenom_spec_data_type", 0) or 0)
    fac, hint = _units_factor(d.get("ordinate_axis_units_lab", ""))
    inverse = num == _FORCE and den in _KIND_OF_TYPE
    if inverse:  # dynamic stiffness / impedance / apparent mass: invert to a compliance-type FRF
        kind = _KIND_OF_TYPE[den]
        if np.any(h == 0):
            raise InputError(f"{where}: inverse FRF (force over motion) has a zero value",
                             path=src)
        h = 1.0 / h
        fac = 1.0  # labels of inverse FRFs are not parsed: SI assumed
    elif num in _KIND_OF_TYPE:
        kind = _KIND_OF_TYPE[num]
    elif hint is not None:
        kind = hint
    elif kind_default is not None:
        kind = kind_default
    else:
        kind = "receptance"
        warnings.warn(f"{src}: {where} does not say whether it is a receptance, mobility or "
                      "accelerance (ordinate type 0/1, no units label): read as receptance (m/N)",
                      UserWarning, stacklevel=3)
    h = h * fac
    lines = _id_lines(d)
    coh = coherences.get(_dof_key(d))
    coherence = None
    if coh is not None and coh[0].shape == x.shape and np.allclose(coh[0], x):
        coherence = np.clip(coh[1], 0.0, 1.0)
    return FRF(x, h, kind=kind, tension_N=_tension_from_ids(lines), sensor=_sensor_from(d, lines),
               coherence=coherence, source=src,
               provenance={"path": src, "sha256": sha, "rows": int(x.size), "dataset": i + 1})


def write_uff(path, frfs, *, binary: bool = False, mode: str = "overwrite") -> None:
    """Write FRFs as UFF dataset 58 (function type 4, force denominator), ASCII or binary.

    ID line 1 carries ``tension_N=<T> sensor=<s>`` so :func:`read_uff` recovers them; each FRF's
    coherence, if any, follows as a function-type-6 dataset with the same DOF. Response node
    numbers count the FRFs from 1, direction +Z (transverse), reference node 1 +Z. Abscissae are
    written one per value (uneven spacing, format E13.5, i.e. 6 significant digits, as the UFF
    standard fixes); ordinates in double precision.
    """
    import pyuff

    sets = []
    for n, frf in enumerate(frfs, start=1):
        if frf.kind not in _TYPE_OF_KIND:
            raise InputError(f"FRF {frf.label}: unknown kind {frf.kind!r}", path=path)
        ident = " ".join(x for x in (
            f"tension_N={frf.tension_N:g}" if frf.tension_N is not None else "",
            f"sensor={frf.sensor}" if frf.sensor else "") if x) or "beltid FRF"
        common = dict(binary=int(bool(binary)), id1=ident[:80], id2="beltid", id3="NONE",
                      id4="NONE", id5="NONE", rsp_node=n, rsp_dir=3, ref_node=1, ref_dir=3,
                      rsp_ent_name=(str(frf.sensor)[:10] if frf.sensor else "NONE"),
                      ref_ent_name="NONE", abscissa_spacing=0, abscissa_spec_data_type=18,
                      abscissa_axis_units_lab="Hz", x=np.asarray(frf.frequency_Hz, float))
        sets.append(pyuff.prepare_58(func_type=_FUNC_FRF, data=np.asarray(frf.H, complex),
                                     ordinate_spec_data_type=_TYPE_OF_KIND[frf.kind],
                                     ordinate_axis_units_lab=_UNITS_OF_KIND[frf.kind],
                                     orddenom_spec_data_type=_FORCE,
                                     orddenom_axis_units_lab="N", **common))
        if frf.coherence is not None:
            sets.append(pyuff.prepare_58(func_type=_FUNC_COHERENCE,
                                         data=np.asarray(frf.coherence, float),
                                         ordinate_spec_data_type=0, orddenom_spec_data_type=0,
                                         **common))
    if not sets:
        raise InputError("no FRF to write", path=path)
    if mode not in ("overwrite", "add"):
        raise ValueError(f"mode must be 'overwrite' or 'add', not {mode!r}")
    try:
        if mode == "overwrite" and Path(path).exists():
            # pyuff 2.5 reopens the file with 'wb' after writing a binary set's header in
            # 'overwrite' mode, losing that header: start from an empty file and append instead.
            Path(path).unlink()
        pyuff.UFF(str(path)).write_sets(sets, mode="add")
    except Exception as exc:
        raise InputError(f"cannot write the UFF file ({exc})", path=path) from exc


__all__ = ["read_uff", "write_uff"]
