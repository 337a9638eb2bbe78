"""Typed, unit-named structures that the readers of :mod:`beltid.io` return.

Every array is SI, named with its unit suffix as in docs/data.md. ``source`` is the file the data came from
(``'-'`` for standard input), kept so later errors and the store's provenance can name it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class DecaySeries:
    """Belt-weight free decay (docs/data.md §1): time and one motion signal of the weight.

    ``signal`` is displacement (m), velocity (m/s) or acceleration (m/s^2) as ``quantity`` says.
    """

    time_s: np.ndarray
    signal: np.ndarray
    quantity: str  # 'displacement_m' | 'velocity_m_s' | 'acceleration_m_s2'
    source: str = ""
    provenance: dict = field(default_factory=dict)  # path, sha256, rows
    length_m: float | None = None
    mass_kg: float | None = None
    ribs: int | None = None

    @property
    def fs_Hz(self) -> float:
        return 1.0 / float(np.median(np.diff(self.time_s)))


@dataclass
class ModalTable:
    """Belt-weight modal parameters, one row per specimen (docs/data.md §1 'modal table')."""

    length_m: np.ndarray
    mass_kg: np.ndarray
    frequency_Hz: np.ndarray
    damping_ratio: np.ndarray
    ribs: np.ndarray | None = None
    source: str = ""
    provenance: dict = field(default_factory=dict)  # path, sha256, rows


@dataclass
class FrequencyTable:
    """Span natural frequencies, long format (docs/data.md §2)."""

    tension_N: np.ndarray
    mode: np.ndarray
    frequency_Hz: np.ndarray
    sensor: np.ndarray | None = None
    uncertainty_Hz: np.ndarray | None = None
    source: str = ""
    provenance: dict = field(default_factory=dict)  # path, sha256, rows

    def __len__(self):
        return len(self.frequency_Hz)


@dataclass
class DampingTable:
    """Modal damping ratios, long format (docs/data.md §4). Viscous ratio; 2 xi = eta."""

    tension_N: np.ndarray
    mode: np.ndarray
    damping_ratio: np.ndarray
    sensor: np.ndarray | None = None
    uncertainty: np.ndarray | None = None
    frequency_Hz: np.ndarray | None = None
    source: str = ""
    provenance: dict = field(default_factory=dict)  # path, sha256, rows

    def __len__(self):
        return len(self.damping_ratio)


@dataclass
class FRF:
    """One measured or simulated frequency response function (docs/data.md §3).

    ``H`` is complex, in m/N for receptance (m/s/N mobility, m/s^2/N accelerance as ``kind`` says);
    ``frequency_Hz`` strictly increasing.
    """

    frequency_Hz: np.ndarray
    H: np.ndarray
    kind: str = "receptance"  # 'receptance' | 'mobility' | 'accelerance'
    tension_N: float | None = None
    sensor: str | None = None
    coherence: np.ndarray | None = None
    source: str = ""
    provenance: dict = field(default_factory=dict)  # path, sha256, rows
    #: (lo, hi) in Hz: where the force spectrum of the test excited the structure (``beltid
    #: frf``, the ``force_band`` column of docs/data.md §3), None if unknown
    force_band_Hz: tuple | None = None
    #: the analysis window of a Welch estimate (``beltid frf``: the ``window`` column of
    #: docs/data.md §3), None if unknown; fit-frf models the window's smoothing only when known
    window: str | None = None

    @property
    def label(self) -> str:
        parts = []
        if self.tension_N is not None:
            parts.append(f"{self.tension_N:g} N")
        if self.sensor:
            parts.append(str(self.sensor))
        return ", ".join(parts) or (self.source or "frf")


@dataclass
class TimeSeries:
    """Time series with several named channels (span free response, force/response records).

    ``channels`` maps the CSV column name (e.g. ``disp_mid_m``, ``force_N``) to its array.
    """

    time_s: np.ndarray
    channels: dict
    source: str = ""
    provenance: dict = field(default_factory=dict)  # path, sha256, rows
    tension_N: float | None = None

    @property
    def fs_Hz(self) -> float:
        return 1.0 / float(np.median(np.diff(self.time_s)))

    def sensors(self, prefix="disp_", suffix="_m") -> dict:
        """Map sensor name -> array for columns named ``<prefix><sensor><suffix>``."""
        return {k[len(prefix):-len(suffix)]: v for k, v in self.channels.items()
                if k.startswith(prefix) and k.endswith(suffix) and len(k) > len(prefix) + len(suffix)}


@dataclass
class Specimen:
    """One entry of a manifest (docs/data.md §1): a file and its metadata."""

    file: str
    length_m: float | None = None
    mass_kg: float | None = None
    tension_N: float | None = None
    extra: dict = field(default_factory=dict)


def frf_provenance(frfs) -> list:
    """The distinct input-file provenances (path, sha256, rows) of a list of FRFs, in order (a
    UFF file's per-dataset index left out), for a result's ``input_files``."""
    out = []
    for fr in frfs:
        p = dict(getattr(fr, "provenance", {}) or {})
        p.pop("dataset", None)
        if p and p not in out:
            out.append(p)
    return out
