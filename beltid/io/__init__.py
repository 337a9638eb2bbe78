"""Input layer: readers and validators for every input of docs/data.md (see :mod:`beltid.io.readers`).

The names below are imported on first use (PEP 562), so that ``beltid.io.config`` -- which a
worker process needs to set up a simulator -- does not import pandas (~0.3 s) with the readers.
"""

import importlib

_EXPORTS = {
    "beltid.io.config": ("Config", "load_config", "read_manifest"),
    "beltid.io.csvtable": ("RawTable", "read_bytes", "read_csv"),
    "beltid.io.readers": ("check_time_axis", "detect_kind", "read_damping", "read_decay",
                          "read_force_response", "read_frequencies", "read_frf", "read_modal",
                          "read_timeseries", "sampling_jitter"),
    "beltid.io.types": ("FRF", "DampingTable", "DecaySeries", "FrequencyTable", "ModalTable",
                        "Specimen", "TimeSeries"),
}
_WHERE = {name: mod for mod, names in _EXPORTS.items() for name in names}

__all__ = list(_WHERE)


def __getattr__(name):
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module 'beltid.io' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
