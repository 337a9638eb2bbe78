"""The HDF5 result store: :func:`write_run`, :func:`list_runs`, :func:`read_run`."""

from beltid.store.hdf5 import SCHEMA, SCHEMA_VERSION, list_runs, read_run, utc_now, write_run

__all__ = ["SCHEMA", "SCHEMA_VERSION", "list_runs", "read_run", "utc_now", "write_run"]
