"""The HDF5 result store: :func:`write_run`, :func:`list_runs`, :func:`read_run`; :func:`check_store`
before a run, :func:`save_side_store` for a run the store could not take."""

from beltid.store.hdf5 import (SCHEMA, SCHEMA_VERSION, check_store, check_writable, list_runs,
                               read_run, save_side_store, utc_now, write_run)

__all__ = ["SCHEMA", "SCHEMA_VERSION", "check_store", "check_writable", "list_runs", "read_run",
           "save_side_store", "utc_now", "write_run"]
