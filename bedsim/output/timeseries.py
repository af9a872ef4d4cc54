"""Streaming CF-1.10 netCDF time series: one record per output interval, synced as it goes.

Format. A run appends records for hours; a killed run must leave a readable file that
holds every record appended before the last sync. HDF5-based netCDF-4 files can be left
unreadable by a process killed while they are open, so the writer uses the classic
format ``NETCDF3_64BIT_OFFSET``: a fixed header, then one record per time along the
unlimited dimension ``time``. `Dataset.sync` writes the records and the record count to
the file, so after a sync everything appended so far survives a killed process (not a
power loss: the operating system still has to write its cache to disk). The classic
format has no 64-bit integers: counts are int32 (a count that may exceed 2**31 - 1 is
declared float64 in the registry) and integer attributes must fit in int32.

Layout::

    dimensions:  time = UNLIMITED, nv = 2 (only with interval means or counts),
                 the fixed dimensions given at creation (tracked, grain, ...)
    variables:   time (time)                float64 [s], seconds since the run start
                 time_bounds (time, nv)     float64 [s], start and end of each interval
                 <name> (time[, fixed])     one per registered `Variable`
    attributes:  Conventions = "CF-1.10", title, source, history, then the caller's

Every variable carries units (none for flag variables), long_name, cell_methods
(``time: mean`` for interval means, ``time: sum`` for counts within the interval,
``time: point`` for instantaneous values) and, for float64 variables, ``_FillValue =
NaN``. Integer variables carry no _FillValue: `TimeSeriesWriter.append` takes every
variable in every record, so they are never missing, and they read back as int32 (a
_FillValue would make xarray promote them to float64).

Time coordinate. ``time`` counts simulated seconds since the run start, with the CF
attributes of `bedsim.output.variables.TIME_ATTRIBUTES`: units ``"seconds since
2000-01-01 00:00:00"`` (CF-1.10 section 4.4 wants a reference date, which simulated time
lacks, so a fixed conventional instant stands for the run start and a ``comment`` says
so), ``standard_name = "time"``, ``calendar = "standard"``, ``axis = "T"`` and no
``_FillValue``. ``time_bounds`` (section 7.1) gives the interval that each mean or count
covers and inherits those attributes. The numbers stored are the seconds since the run
start either way: read the file with ``decode_times=False`` (and
``decode_timedelta=False``), as `read_time_series` does, to get them as floats. Files
written by an earlier bedsim have units ``"s"``; they read back the same.

Header growth. Changing the classic header after records exist rewrites the whole file
if the header grows, which a killed process would leave damaged. So global attributes
that are filled in at the end of a run (e.g. ``tau_star``, ``phi_mean``) are reserved
at creation (NaN placeholders, see `bedsim.output.variables.summary_placeholders`), and
`TimeSeriesWriter.set_attributes` only updates reserved attributes with values that are
no larger. For the same reason, resuming a file does not extend its history.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import netCDF4
import numpy as np
import xarray as xr

from bedsim.pause import pause_point

from bedsim.atomic import atomic_output
from bedsim.errors import BedsimError, OutputExistsError
from bedsim.output.variables import TIME, TIME_ATTRIBUTES, Variable
from bedsim.provenance import history_entry, source_attribute

__all__ = [
    "TimeSeriesWriter",
    "read_time_series",
    "truncate_records",
    "history_entry",
    "FILE_FORMAT",
    "TIME_BOUNDS",
    "BOUNDS_DIMENSION",
]

FILE_FORMAT = "NETCDF3_64BIT_OFFSET"
"""The classic netCDF format every time series is written in (see the module docstring)."""
TIME_BOUNDS = "time_bounds"
"""Name of the interval bounds variable (start, end) of each record [s]."""
BOUNDS_DIMENSION = "nv"
"""Name of the length-2 dimension of `TIME_BOUNDS`."""

_PROVENANCE_ATTRIBUTES = ("Conventions", "title", "source", "history")
_INT32 = np.iinfo(np.int32)
_NC_ALIGNMENT = 4
"""Classic-format attribute values are padded to a multiple of 4 bytes."""


def _as_int32(name: str, values: np.ndarray) -> np.ndarray:
    """Integral `values` as int32; ValueError for NaN, fractions or values out of range."""
    if values.dtype == np.bool_ or np.issubdtype(values.dtype, np.integer):
        wide = values.astype(np.int64)
    elif np.issubdtype(values.dtype, np.floating):
        if not np.all(np.isfinite(values)) or np.any(values != np.round(values)):
            raise ValueError(f"{name}: int32 values must be whole numbers (no NaN or fractions)")
        wide = values.astype(np.float64)
    else:
        raise ValueError(f"{name}: expected numbers, got {values.dtype} values")
    if np.any(wide < _INT32.min) or np.any(wide > _INT32.max):
        raise ValueError(
            f"{name}: values outside the int32 range (the classic netCDF format has no "
            f"64-bit integers: store such a number as float64 or text)"
        )
    return wide.astype(np.int32)


def _as_float64(name: str, values: np.ndarray) -> np.ndarray:
    """Numeric `values` as float64; ValueError for anything else."""
    if values.dtype != np.bool_ and not np.issubdtype(values.dtype, np.number):
        raise ValueError(f"{name}: expected numbers, got {values.dtype} values")
    return values.astype(np.float64)


def _attribute_value(name: str, value: Any) -> str | np.ndarray | np.generic:
    """`value` as a classic-format attribute: str, float64 or int32 (scalar or 1-d)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, int, float, np.generic, Sequence, np.ndarray)):
        array = np.asarray(value)
        if array.ndim > 1 or array.size == 0:
            raise ValueError(f"attribute {name}: expected a number, a 1-d list or a string")
        if array.dtype == np.bool_ or np.issubdtype(array.dtype, np.integer):
            stored = _as_int32(f"attribute {name}", array)
        else:
            stored = _as_float64(f"attribute {name}", array)
        return stored[()] if stored.ndim == 0 else stored
    raise ValueError(f"attribute {name}: cannot store a {type(value).__name__}")


def _padded_size(value: str | np.ndarray | np.generic) -> int:
    """Bytes that `value` takes in a classic-format header (padded to 4 bytes)."""
    size = len(value.encode("utf-8")) if isinstance(value, str) else np.asarray(value).nbytes
    return -(-size // _NC_ALIGNMENT) * _NC_ALIGNMENT


def _update_in_place(name: str, reserved: Any, value: Any) -> str | np.ndarray | np.generic:
    """`value` in the type of the `reserved` attribute, refused if it would grow the header."""
    stored = _attribute_value(name, value)
    if isinstance(reserved, str):
        if not isinstance(stored, str):
            raise ValueError(f"attribute {name} was reserved as a string, got {value!r}")
    else:
        reserved_array = np.asarray(reserved)
        stored_array = np.asarray(stored)
        if isinstance(stored, str) or stored_array.size != reserved_array.size:
            raise ValueError(
                f"attribute {name} was reserved as {reserved_array.size} "
                f"{reserved_array.dtype} value(s), got {value!r}"
            )
        if np.issubdtype(reserved_array.dtype, np.integer):
            converted = _as_int32(f"attribute {name}", stored_array)
        else:
            converted = _as_float64(f"attribute {name}", stored_array)
        stored = converted.reshape(reserved_array.shape)[()]
    if _padded_size(stored) > _padded_size(reserved):
        raise ValueError(
            f"attribute {name}: {value!r} is larger than the value reserved at creation "
            f"(a classic netCDF header that grows rewrites the whole file)"
        )
    return stored


def _check_registry(variables: Sequence[Variable]) -> tuple[Variable, ...]:
    """The registry as a tuple; ValueError for repeated or reserved names."""
    registry = tuple(variables)
    names = [variable.name for variable in registry]
    if not registry:
        raise ValueError("a time series needs at least one variable")
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ValueError(f"variables declared more than once: {', '.join(repeated)}")
    if TIME_BOUNDS in names:
        raise ValueError(f"{TIME_BOUNDS!r} is the writer's own variable")
    return registry


def _check_sync_every(sync_every: int) -> int:
    """`sync_every` as an int >= 1; ValueError otherwise."""
    if (
        isinstance(sync_every, bool)
        or not isinstance(sync_every, (int, np.integer))
        or sync_every < 1
    ):
        raise ValueError(f"sync_every must be an integer >= 1, got {sync_every!r}")
    return int(sync_every)


def _has_intervals(variables: Iterable[Variable]) -> bool:
    """Whether any variable is an interval mean or count (so records need time bounds)."""
    return any(variable.cell_method != "point" for variable in variables)


def _declare_variable(dataset: netCDF4.Dataset, variable: Variable) -> None:
    """Define `variable` with its CF attributes in a dataset in define mode."""
    fill_value = np.float64(np.nan) if variable.dtype == "f8" else None
    declared = dataset.createVariable(
        variable.name, variable.dtype, variable.dims, fill_value=fill_value
    )
    attributes: dict[str, Any] = {"long_name": variable.long_name}
    if variable.units is not None:
        attributes["units"] = variable.units
    if variable.standard_name is not None:
        attributes["standard_name"] = variable.standard_name
    if variable.flag_values:
        attributes["flag_values"] = np.array(variable.flag_values, dtype=variable.dtype)
        attributes["flag_meanings"] = variable.flag_meanings
    attributes["cell_methods"] = variable.cell_methods
    if variable.comment is not None:
        attributes["comment"] = variable.comment
    declared.setncatts(attributes)


def _declare_time(dataset: netCDF4.Dataset, with_bounds: bool) -> None:
    """Define the record dimension, the time coordinate and, if asked, its bounds."""
    dataset.createDimension(TIME, None)
    time = dataset.createVariable(TIME, "f8", (TIME,))
    attributes = dict(TIME_ATTRIBUTES)
    if with_bounds:
        attributes["bounds"] = TIME_BOUNDS
        dataset.createDimension(BOUNDS_DIMENSION, 2)
        dataset.createVariable(TIME_BOUNDS, "f8", (TIME, BOUNDS_DIMENSION))
    time.setncatts(attributes)


def _registry_mismatch(dataset: netCDF4.Dataset, variables: tuple[Variable, ...]) -> str | None:
    """How the file's variables differ from the registry, as a short predicate, or None."""
    own = {TIME} | ({TIME_BOUNDS} if _has_intervals(variables) else set())
    expected = {variable.name for variable in variables}
    found = set(dataset.variables) - own
    if TIME not in dataset.variables or TIME not in dataset.dimensions:
        return f"has no {TIME!r} coordinate"
    if not dataset.dimensions[TIME].isunlimited():
        return f"has a fixed-size {TIME!r} dimension"
    if own - set(dataset.variables):
        return f"lacks the variable {TIME_BOUNDS!r}"
    if found != expected:
        parts = []
        if expected - found:
            parts.append("lacks " + ", ".join(sorted(expected - found)))
        if found - expected:
            parts.append("has unregistered " + ", ".join(sorted(found - expected)))
        return " and ".join(parts)
    for variable in variables:
        stored = dataset.variables[variable.name]
        if tuple(stored.dimensions) != variable.dims:
            return f"has {variable.name} along {stored.dimensions}, expected {variable.dims}"
        if np.dtype(stored.dtype).str[1:] != variable.dtype:
            return f"has {variable.name} of type {stored.dtype}, expected {variable.dtype}"
        units = stored.__dict__.get("units")
        if units != variable.units:
            return f"has {variable.name} in units {units!r}, expected {variable.units!r}"
        if stored.__dict__.get("cell_methods") != variable.cell_methods:
            return f"has {variable.name} with cell_methods other than {variable.cell_methods!r}"
    return None


class TimeSeriesWriter:
    """Appends records to a classic-format CF netCDF time series; a context manager.

    Make one with `create` (a new file) or `open_append` (continue an existing one, for
    a resumed run); never call the constructor directly. Each `append` writes one record
    of every registered variable; every `sync_every` records the file is synced, so a
    killed process leaves every record appended before the last sync readable. `close`
    (or leaving the ``with`` block) syncs and closes the file.
    """

    def __init__(
        self,
        dataset: netCDF4.Dataset,
        path: Path,
        variables: tuple[Variable, ...],
        sync_every: int,
    ) -> None:
        dataset.set_auto_maskandscale(False)
        self._dataset = dataset
        self._path = path
        self._variables = variables
        self._sync_every = sync_every
        self._with_bounds = _has_intervals(variables)
        self._shapes = {
            variable.name: tuple(len(dataset.dimensions[name]) for name in variable.dims[1:])
            for variable in variables
        }
        self._records = len(dataset.dimensions[TIME])
        self._unsynced = 0
        self._last_time = (
            float(dataset.variables[TIME][self._records - 1]) if self._records else None
        )

    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        variables: Sequence[Variable],
        *,
        fixed_dims: Mapping[str, int] | None = None,
        attributes: Mapping[str, Any] | None = None,
        title: str = "bedsim time series",
        command: str | None = None,
        sync_every: int = 1,
        overwrite: bool = False,
    ) -> TimeSeriesWriter:
        """Create the time series at `path` with no records; return its writer.

        variables: the registry of what each record holds. fixed_dims: the size of every
        dimension other than ``time`` that the variables use (e.g. ``{"tracked": 3}``).
        attributes: further global attributes (str, float, or int that fits in int32;
        reserve here, e.g. as NaN, every attribute `set_attributes` will fill in later).
        title: the ``title`` attribute. command: the command line recorded in
        ``history`` after a UTC ISO timestamp (default: sys.argv). sync_every: sync the
        file after this many records. The header is written to a temporary file beside
        `path` and renamed onto it, so `path` never holds a partial header.
        Raises OutputExistsError if `path` exists and `overwrite` is false, BedsimError
        if its folder does not exist, ValueError for a bad registry, dimension or
        attribute.
        """
        target = Path(path)
        registry = _check_registry(variables)
        sync_every = _check_sync_every(sync_every)
        dims = dict(fixed_dims or {})
        reserved_dims = {TIME, BOUNDS_DIMENSION}
        for name, size in dims.items():
            if not name.isidentifier() or name in reserved_dims:
                raise ValueError(f"fixed dimension name {name!r} is not allowed")
            if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
                raise ValueError(f"fixed dimension {name} must have an integer size >= 1")
        for variable in registry:
            unknown = [name for name in variable.dims[1:] if name not in dims]
            if unknown:
                raise ValueError(
                    f"variable {variable.name} uses dimension(s) {', '.join(unknown)} "
                    f"missing from fixed_dims"
                )
        extra = dict(attributes or {})
        for name in extra:
            if name in _PROVENANCE_ATTRIBUTES or not name.isidentifier():
                raise ValueError(f"global attribute name {name!r} is not allowed here")
        global_attributes: dict[str, Any] = {
            "Conventions": "CF-1.10",
            "title": title,
            "source": source_attribute("netCDF4", "numpy"),
            "history": history_entry(command),
        }
        global_attributes.update(
            {name: _attribute_value(name, value) for name, value in extra.items()}
        )

        if target.exists() and not overwrite:
            raise OutputExistsError(target)
        if not target.parent.is_dir():
            raise BedsimError(f"{target}: folder {target.parent} does not exist")
        with atomic_output(target) as temporary:
            with netCDF4.Dataset(temporary, mode="w", format=FILE_FORMAT) as dataset:
                dataset.setncatts(global_attributes)
                _declare_time(dataset, _has_intervals(registry))
                for name, size in dims.items():
                    dataset.createDimension(name, int(size))
                for variable in registry:
                    _declare_variable(dataset, variable)
        return cls(netCDF4.Dataset(target, mode="a"), target, registry, sync_every)

    @classmethod
    def open_append(
        cls,
        path: str | os.PathLike[str],
        variables: Sequence[Variable],
        *,
        sync_every: int = 1,
    ) -> TimeSeriesWriter:
        """Reopen the time series at `path` to append after its last synced record.

        The file must be a classic-format time series whose variables are exactly the
        registry's, with the same dims, dtypes, units and cell_methods; fixed dimension
        sizes are taken from the file. Raises BedsimError (one line naming the file) if
        it is missing, not netCDF, of another format or another registry.
        """
        target = Path(path)
        registry = _check_registry(variables)
        sync_every = _check_sync_every(sync_every)
        if not target.is_file():
            raise BedsimError(f"time series {target} does not exist")
        try:
            dataset = netCDF4.Dataset(target, mode="a")
        except OSError as error:
            detail = " ".join(str(error).split())
            raise BedsimError(
                f"time series {target} is not a readable netCDF file: {detail}"
            ) from None
        problem = (
            f"is {dataset.file_format}, not {FILE_FORMAT}"
            if dataset.file_format != FILE_FORMAT
            else _registry_mismatch(dataset, registry)
        )
        if problem is not None:
            dataset.close()
            raise BedsimError(f"time series {target} cannot be continued: it {problem}")
        return cls(dataset, target, registry, sync_every)

    @property
    def path(self) -> Path:
        """The file being written."""
        return self._path

    @property
    def variables(self) -> tuple[Variable, ...]:
        """The registry each record follows."""
        return self._variables

    @property
    def closed(self) -> bool:
        """Whether `close` has been called."""
        return self._dataset is None

    def records(self) -> int:
        """Number of records appended so far (those in the file when it was opened, too)."""
        return self._records

    def last_time(self) -> float | None:
        """Time of the last record [s since the run start], or None if there is none."""
        return self._last_time

    def _open_dataset(self) -> netCDF4.Dataset:
        """The open dataset; ValueError once closed."""
        if self._dataset is None:
            raise ValueError(f"time series {self._path} is closed")
        return self._dataset

    def _record(self, values: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Every registered variable's value for one record, checked and in its dtype."""
        names = {variable.name for variable in self._variables}
        missing = [variable.name for variable in self._variables if variable.name not in values]
        unknown = sorted(str(name) for name in values if name not in names)
        if missing or unknown:
            parts = []
            if missing:
                parts.append("missing " + ", ".join(missing))
            if unknown:
                parts.append("unknown " + ", ".join(unknown))
            raise ValueError(f"record for {self._path}: {'; '.join(parts)}")
        record: dict[str, np.ndarray] = {}
        for variable in self._variables:
            array = np.asarray(values[variable.name])
            shape = self._shapes[variable.name]
            if array.shape != shape:
                raise ValueError(
                    f"{variable.name}: shape {array.shape}, expected {shape} "
                    f"(dims {variable.dims[1:]})"
                )
            convert = _as_float64 if variable.dtype == "f8" else _as_int32
            record[variable.name] = convert(variable.name, array)
        return record

    def append(
        self,
        time_s: float,
        values: Mapping[str, float | np.ndarray],
        *,
        interval_start_s: float | None = None,
    ) -> None:
        """Write one record at time `time_s` [s since the run start].

        values: every registered variable, by name; a scalar for a ``("time",)``
        variable, an array of the fixed dimensions' shape otherwise. interval_start_s:
        start of the interval the record's means and counts cover [s]; default the
        previous record's time (0 for the first record). Everything is checked before
        anything is written. Raises ValueError for a missing or unknown variable, a bad
        shape or value, or a time that is not finite and after the last record (and
        after interval_start_s when the file holds interval means or counts).
        """
        dataset = self._open_dataset()
        time = float(time_s)
        previous = self._last_time
        if not math.isfinite(time) or time < 0.0 or (previous is not None and time <= previous):
            after = f"after the last record's {previous!r} s" if previous is not None else ">= 0"
            raise ValueError(f"record time {time_s!r} s must be finite and {after}")
        start = float(interval_start_s) if interval_start_s is not None else (previous or 0.0)
        if self._with_bounds and not (math.isfinite(start) and 0.0 <= start < time):
            raise ValueError(
                f"interval start {start!r} s must be finite, >= 0 and before the record "
                f"time {time!r} s"
            )
        record = self._record(values)
        index = self._records
        for k, (name, array) in enumerate(record.items()):
            dataset.variables[name][index, ...] = array
            if k == 0:
                pause_point("record-write")
        if self._with_bounds:
            dataset.variables[TIME_BOUNDS][index, :] = np.array([start, time])
        dataset.variables[TIME][index] = time
        self._records = index + 1
        self._last_time = time
        self._unsynced += 1
        if self._unsynced >= self._sync_every:
            self.sync()

    def append_block(self, times_s: np.ndarray, values: Mapping[str, np.ndarray]) -> None:
        """Write several records at once: times_s float64 (k,) [s], increasing and after
        the last record; values: every registered variable as an array of shape
        (k, fixed dims...). For variables without interval bounds (trajectories,
        snapshots): one write per variable instead of one per record and variable.
        Checks as `append` does, before anything is written; syncs once."""
        dataset = self._open_dataset()
        times = np.asarray(times_s, dtype=np.float64)
        k = times.shape[0]
        if self._with_bounds:
            raise ValueError(f"{self._path}: interval records go one at a time (append)")
        if k == 0:
            return
        previous = self._last_time
        steps = np.diff(times)
        if not (np.all(np.isfinite(times)) and times[0] >= 0.0 and np.all(steps > 0.0)
                and (previous is None or times[0] > previous)):
            raise ValueError(f"record times must be finite, increasing and after {previous!r} s")
        block: dict[str, np.ndarray] = {}
        for variable in self._variables:
            if variable.name not in values:
                raise ValueError(f"record block for {self._path}: missing {variable.name}")
            array = np.asarray(values[variable.name])
            shape = (k, *self._shapes[variable.name])
            if array.shape != shape:
                raise ValueError(f"{variable.name}: shape {array.shape}, expected {shape}")
            convert = _as_float64 if variable.dtype == "f8" else _as_int32
            block[variable.name] = convert(variable.name, array)
        unknown = sorted(set(values) - set(block))
        if unknown:
            raise ValueError(f"record block for {self._path}: unknown {', '.join(unknown)}")
        index = self._records
        for name, array in block.items():
            dataset.variables[name][index:index + k, ...] = array
        dataset.variables[TIME][index:index + k] = times
        self._records = index + k
        self._last_time = float(times[-1])
        self.sync()

    def sync(self) -> None:
        """Write every appended record and the record count to the file."""
        self._open_dataset().sync()
        self._unsynced = 0

    def set_attributes(self, **attributes: Any) -> None:
        """Update global attributes reserved at creation, then sync.

        Each value must have the reserved attribute's kind (string, or as many numbers;
        int32 attributes take whole numbers only) and be no larger, so the header keeps
        its size and no record moves. Raises ValueError otherwise, before changing any.
        """
        dataset = self._open_dataset()
        present = set(dataset.ncattrs())
        updates: dict[str, Any] = {}
        for name, value in attributes.items():
            if name not in present:
                raise ValueError(
                    f"global attribute {name} was not reserved at creation of {self._path} "
                    f"(a classic netCDF header that grows rewrites the whole file)"
                )
            updates[name] = _update_in_place(name, dataset.getncattr(name), value)
        if updates:
            dataset.sync()
            dataset.setncatts(updates)
            self.sync()

    def close(self) -> None:
        """Sync and close the file; a second call does nothing."""
        if self._dataset is not None:
            self._dataset.close()
            self._dataset = None
            self._unsynced = 0

    def __enter__(self) -> TimeSeriesWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


def truncate_records(path: str | os.PathLike[str], records: int) -> None:
    """Keep only the first ``records`` records of the time series at ``path``.

    The classic format cannot shrink its record dimension in place, so the file is
    copied (dimensions, variables, attributes, the first records) to a temporary file
    beside it and renamed onto it. Does nothing when the file holds no more records.
    """
    source = Path(path)
    with netCDF4.Dataset(source, "r") as old:
        if len(old.dimensions[TIME]) <= records:
            return
        with atomic_output(source) as temporary:
            with netCDF4.Dataset(temporary, "w", format=FILE_FORMAT) as new:
                old.set_auto_maskandscale(False)
                new.set_auto_maskandscale(False)
                for name, dim in old.dimensions.items():
                    new.createDimension(name, None if dim.isunlimited() else len(dim))
                new.setncatts({name: old.getncattr(name) for name in old.ncattrs()})
                for name, var in old.variables.items():
                    attrs = {a: var.getncattr(a) for a in var.ncattrs()}
                    fill = attrs.pop("_FillValue", None)
                    copy = new.createVariable(name, var.dtype, var.dimensions, fill_value=fill)
                    copy.setncatts(attrs)
                    if var.dimensions and var.dimensions[0] == TIME:
                        if records:
                            copy[:records, ...] = var[:records, ...]
                    else:
                        copy[...] = var[...]


def read_time_series(path: str | os.PathLike[str]) -> xr.Dataset:
    """Load a time series written by `TimeSeriesWriter` into memory, times undecoded.

    Returns an xarray Dataset with ``time`` as float64 seconds since the run start
    (decode_times and decode_timedelta off), every variable in its stored dtype and the
    file closed again. Raises BedsimError (one line naming the file) if it is missing or
    not a readable netCDF file.
    """
    source = Path(path)
    if not source.exists():
        raise BedsimError(f"time series {source} does not exist")
    if not source.is_file():
        raise BedsimError(f"time series {source} is not a regular file")
    try:
        with xr.open_dataset(
            source, engine="netcdf4", decode_times=False, decode_timedelta=False
        ) as dataset:
            return dataset.load()
    except (OSError, ValueError, RuntimeError, KeyError, IndexError) as error:
        detail = " ".join(str(error).split()) or type(error).__name__
        raise BedsimError(f"time series {source} is not a readable netCDF file: {detail}") from None
