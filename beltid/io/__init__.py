"""Input layer: readers and validators for every input of docs/data.md (see :mod:`beltid.io.readers`)."""

from beltid.io.config import Config, load_config, read_manifest
from beltid.io.csvtable import RawTable, read_bytes, read_csv
from beltid.io.readers import (check_time_axis, detect_kind, read_damping, read_decay,
                               read_force_response, read_frequencies, read_frf, read_modal,
                               read_timeseries, sampling_jitter)
from beltid.io.types import (FRF, DampingTable, DecaySeries, FrequencyTable, ModalTable,
                             Specimen, TimeSeries)

__all__ = [
    "Config", "load_config", "read_manifest", "RawTable", "read_bytes", "read_csv",
    "check_time_axis", "detect_kind", "read_damping", "read_decay", "read_force_response",
    "read_frequencies", "read_frf", "read_modal", "read_timeseries", "sampling_jitter", "FRF",
    "DampingTable", "DecaySeries", "FrequencyTable", "ModalTable", "Specimen", "TimeSeries",
]
