"""Reading and writing IMU records in the canonical format.

Canonical CSV: a header row, then one row per IMU sample, columns
``t,gx,gy,gz,ax,ay,az`` (s, rad/s, m/s^2, body axes) required, ``depth`` (m, positive down)
or ``pressure`` (Pa absolute) optional, ``temp`` (°C) optional, ``mx,my,mz`` (the
magnetometer, µT, body axes) optional, all three or none.  An empty or NaN depth or
magnetometer cell means no sample of that channel at that time.  ``.npz`` files use the
same names (numeric arrays, not booleans).

:func:`read_record` reads CSV written with ``\n`` or ``\r\n`` line ends, an optional UTF-8
byte-order mark, spaces around cells and RFC 4180 double quotes (``"t","gx",...`` and
``"1.25"``; a quoted number may not hold a comma).  A name ending in ``.gz`` (``rec.csv.gz``)
is gzip-compressed CSV; rows are counted in the decompressed text.  Time stamps may be in s,
ms, us or ns (``time_units``); the raw units of the other channels are options too.  The
reader converts raw units, applies a calibration and validates the record; anything it cannot
use raises :class:`jaxins.RecordError` with one sentence naming the row and column (file rows
count from 1, the header row and blank rows above it included).  Rows are never dropped.
Repeated time stamps (``dt = 0``) are kept as samples with a zero step: integrating over a
zero step changes nothing, while the measurement updates of such a sample (tilt from gravity,
depth) still happen.  Gaps and irregular sampling are carried as per-step ``dt``; gaps longer
than ``gap_factor`` nominal steps are reported in :attr:`ImuRecord.warnings`.  Stamps that
scatter about a regular clock (taken when each sample arrives, or rounded to a coarse tick)
are replaced by that clock, with a warning (``stamps``; :mod:`jaxins.stamps`).
:func:`describe` returns the facts the ``jaxins summary`` command prints.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
import stat
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from jaxtyping import Float

from jaxins._errors import RecordError
from jaxins.record import LONG_AXES, ImuRecord
from jaxins.stamps import STAMP_MODES, stamp_clock

__all__ = [
    "ACCEL_UNITS",
    "CANONICAL_COLUMNS",
    "GYRO_UNITS",
    "MAG_COLUMNS",
    "MAG_UNITS",
    "PRESSURE_UNITS",
    "REQUIRED_COLUMNS",
    "TIME_UNITS",
    "Calibration",
    "describe",
    "read_record",
    "write_record",
]

REQUIRED_COLUMNS = ("t", "gx", "gy", "gz", "ax", "ay", "az")
MAG_COLUMNS = ("mx", "my", "mz")
CANONICAL_COLUMNS = (*REQUIRED_COLUMNS, "depth", "pressure", "temp", *MAG_COLUMNS)
#: factor from each raw gyro unit to rad/s
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
#: accelerometer units; "g" is multiplied by :data:`STANDARD_GRAVITY`
ACCEL_UNITS = ("m/s^2", "g")
#: the accelerometer's unit ``g``: standard gravity (ISO 80000-3), in which datasheets give
#: sensitivities, whatever the site's gravity ``g`` is
STANDARD_GRAVITY = 9.80665
#: factor from each raw magnetometer unit to µT
MAG_UNITS = {"uT": 1.0, "nT": 1e-3, "gauss": 100.0}
#: the median magnitude of a magnetometer's field in µT: the Earth's is 22 to 67 µT, and a
#: magnitude outside this range is a unit slip (nT read as µT, gauss read as µT) or a dead
#: sensor
_MAG_PLAUSIBLE_UT = (5.0, 500.0)
#: factor from each raw pressure unit to Pa
PRESSURE_UNITS = {"Pa": 1.0, "kPa": 1e3, "dbar": 1e4, "bar": 1e5}
#: factor from each raw time unit to s
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_TIME_UNIT_NAMES = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}

# Plausibility limits for the unit checks (see read_record).
_GYRO_MAX_RAD_S = 40.0  # beyond the 2000 °/s (34.9 rad/s) full scale of MEMS gyros
_GYRO_STATIC_MEDIAN_RAD_S = 3.0  # median |ω| of a record whose |f| stays near g
_ACCEL_NEVER_GRAVITY = 0.05  # |f| below 0.05 g almost everywhere: it never reads gravity
_ACCEL_REST_IN_G = (0.8, 1.25)  # a rest magnitude in this range (m/s^2) is 1 g read as m/s^2
_ACCEL_REST_G_IN_MS2 = (6.0, 14.0)  # a rest magnitude of ~9.8 "g" is m/s^2 read as g
# The gyro range check must not blame the units for a few corrupt cells (one 1e308 cell is
# an outlier, left to the outlier screen downstream): the units are judged wrong only when
# at least this many samples, and this fraction of them, exceed _GYRO_MAX_RAD_S.
_GYRO_UNIT_MIN_SAMPLES = 3
_GYRO_UNIT_MIN_FRACTION = 1e-3
# Nominal (median) time step limits, s.  MEMS IMUs sample at tens of Hz to tens of kHz: a
# median step of 1 s or more (1 Hz or less) is a record stamped in ms, us or ns read as s,
# and one below 10 us (above 100 kHz) is a record stamped in s read as ms or finer.
_STEP_MAX_S = 1.0  # refused from this step up (1 Hz and below: ms stamps of a 1 kHz IMU)
_STEP_MIN_S = 1e-5  # refused below this step (above 100 kHz)
# Rates of most IMUs, Hz; a unit giving one of these is named first when a step is refused.
_TYPICAL_RATES_HZ = (10.0, 1e4)


def write_record(
    path: str | os.PathLike[str], record: ImuRecord, *, significant_digits: int = 9
) -> None:
    """Write ``record`` as canonical CSV (or ``.npz`` when ``path`` ends in ``.npz``).

    Missing depth samples (NaN) are written as empty cells.  Values keep
    ``significant_digits`` significant digits; time stamps keep that many digits of the
    smallest positive step (up to 17), so long or epoch-based records keep their steps.
    """
    path = os.fspath(path)
    columns = {"t": record.t}
    for i, axis in enumerate("xyz"):
        columns[f"g{axis}"] = record.gyro[:, i]
    for i, axis in enumerate("xyz"):
        columns[f"a{axis}"] = record.accel[:, i]
    if record.depth is not None:
        columns["depth"] = record.depth
    if record.temp is not None:
        columns["temp"] = record.temp
    if record.mag is not None:
        for i, name in enumerate(MAG_COLUMNS):
            columns[name] = record.mag[:, i]
    if path.endswith(".npz"):
        np.savez_compressed(path, **columns)
        return
    fmt = f"%.{significant_digits}g"
    # time stamps keep ``significant_digits`` digits of the step, however large t gets
    steps = np.diff(record.t)
    positive = steps[steps > 0]
    span = np.max(np.abs(record.t)) / np.min(positive) if positive.size else 1.0
    t_digits = min(17, significant_digits + max(0, math.ceil(math.log10(max(span, 1.0)))))
    formats = [f"%.{t_digits}g"] + [fmt] * (len(columns) - 1)
    data = np.column_stack(list(columns.values()))
    with open(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(columns) + "\n")
        for row in data:
            cells = ("" if np.isnan(v) else f % v for f, v in zip(formats, row, strict=True))
            handle.write(",".join(cells) + "\n")


# --------------------------------------------------------------------------- calibration


@dataclass(frozen=True)
class Calibration:
    """Per-axis scale factor and offset of the gyros and accelerometers.

    The sensor model ``raw = scale * true + offset`` (per body axis, after unit conversion)
    is inverted: ``corrected = (raw - offset) / scale``.  Offsets are in rad/s (gyro) and
    m/s^2 (accelerometer); scales are dimensionless (1 = perfect).  The paper corrects the
    scale factors this way before the signals enter the filter; its filter estimates the
    biases, so offsets are optional.

    JSON form (any key may be left out)::

        {"gyro": {"scale": [1, 1, 1], "offset": [0, 0, 0]},
         "accel": {"scale": [1.01, 0.99, 1.0], "offset": [0.05, 0, -0.02]}}

    A scalar applies to all three axes.
    """

    gyro_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gyro_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    accel_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("gyro_scale", "gyro_offset", "accel_scale", "accel_offset"):
            _refuse_bool(getattr(self, name), f"calibration {name}")
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (3,))
            if not np.all(np.isfinite(value)):
                raise RecordError(f"calibration {name} must be finite, got {value.tolist()}.")
            if name.endswith("scale") and np.any(value == 0):
                raise RecordError(f"calibration {name} must be non-zero, got {value.tolist()}.")
            object.__setattr__(self, name, tuple(float(v) for v in value))

    @classmethod
    def from_any(
        cls, spec: Calibration | Mapping[str, Any] | str | os.PathLike[str]
    ) -> Calibration:
        """Build from a :class:`Calibration`, a mapping (nested JSON form or flat field
        names like ``gyro_scale``) or the path of a JSON file in the form above."""
        if isinstance(spec, Calibration):
            return spec
        source = "calibration"
        if isinstance(spec, str | os.PathLike):
            source = f"calibration file {os.fspath(spec)}"
            _refuse_non_regular(Path(spec), source, "a JSON file")
            try:
                spec = json.loads(Path(spec).read_text(encoding="utf-8"))
            except OSError as error:
                raise RecordError(f"cannot read {source}: {error.strerror or error}.") from None
            except (json.JSONDecodeError, UnicodeDecodeError) as error:
                raise RecordError(f"{source} is not valid JSON ({error}).") from None
        if not isinstance(spec, Mapping):
            raise RecordError(f"{source} must be a JSON object with 'gyro' and/or 'accel'.")
        fields: dict[str, Any] = {}
        for key, value in spec.items():
            if key in ("gyro", "accel"):
                if not isinstance(value, Mapping) or set(value) - {"scale", "offset"}:
                    raise RecordError(
                        f"{source}: '{key}' must be an object with 'scale' and/or 'offset'."
                    )
                for part, v in value.items():
                    fields[f"{key}_{part}"] = v
            elif key in ("gyro_scale", "gyro_offset", "accel_scale", "accel_offset"):
                fields[key] = value
            else:
                raise RecordError(
                    f"{source} has an unknown key {key!r}; use 'gyro' and 'accel', each with "
                    "'scale' and 'offset'."
                )
        try:
            return cls(**{k: _three(v, f"{source} {k}") for k, v in fields.items()})
        except (TypeError, ValueError) as error:
            if isinstance(error, RecordError):
                raise
            raise RecordError(f"{source}: {error}.") from None

    def apply(
        self, gyro: Float[np.ndarray, "n 3"], accel: Float[np.ndarray, "n 3"]
    ) -> tuple[Float[np.ndarray, "n 3"], Float[np.ndarray, "n 3"]]:
        """Corrected ``(gyro, accel)``: ``(raw - offset) / scale`` (rad/s, m/s^2)."""
        return (
            (gyro - np.asarray(self.gyro_offset)) / np.asarray(self.gyro_scale),
            (accel - np.asarray(self.accel_offset)) / np.asarray(self.accel_scale),
        )


def _has_bool(value: Any) -> bool:
    """Whether ``value`` is or holds a boolean (JSON true/false, which NumPy reads as 1/0)."""
    if isinstance(value, bool | np.bool_):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "b" or (
            value.dtype == object and any(_has_bool(v) for v in value.ravel())
        )
    if isinstance(value, list | tuple):
        return any(_has_bool(v) for v in value)
    return False


def _refuse_bool(value: Any, what: str) -> None:
    if _has_bool(value):
        raise RecordError(
            f"{what} must be a number or three numbers, got {value!r}; true and false are not "
            "numbers."
        )


def _refuse_non_regular(path: Path, source: str, wanted: str) -> None:
    """Refuse a FIFO, device or socket up front: reading one would block or never end."""
    try:
        mode = os.stat(path).st_mode
    except OSError as error:
        raise RecordError(f"cannot read {source}: {error.strerror or error}.") from None
    if stat.S_ISREG(mode):
        return
    kinds = (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    kind = next((name for test, name in kinds if test(mode)), "not a file")
    raise RecordError(
        f"{source} is not a regular file (it is {kind}), so it cannot be read; give the path "
        f"of {wanted}."
    )


def _three(value: Any, what: str) -> tuple[float, float, float]:
    _refuse_bool(value, what)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RecordError(f"{what} must be a number or three numbers, got {value!r}.") from None
    if arr.shape not in ((), (3,)):
        raise RecordError(f"{what} must be a number or three numbers, got {value!r}.")
    b = np.broadcast_to(arr, (3,))
    return (float(b[0]), float(b[1]), float(b[2]))


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class _Table:
    """Columns read from a file, by canonical name, and how to name places in it."""

    columns: dict[str, np.ndarray]
    labels: dict[str, str]  # canonical name -> how to name the column in messages
    where: Callable[[int], str]  # sample index -> "row 12" / "sample 10"
    source: str


def read_record(
    path: str | os.PathLike[str],
    *,
    time_units: str = "s",
    gyro_units: str = "rad/s",
    accel_units: str = "m/s^2",
    pressure_units: str = "Pa",
    mag_units: str = "uT",
    columns: Mapping[str, str] | None = None,
    calibration: Calibration | Mapping[str, Any] | str | os.PathLike[str] | None = None,
    rho: float = 1025.0,
    p_atm: float = 101325.0,
    g: float = 9.80665,
    gap_factor: float = 5.0,
    stamps: str = "auto",
) -> ImuRecord:
    """Read, convert and validate an IMU record (CSV with a header row, or ``.npz``).

    Args:
        path: a regular file; ``.npz`` is read as NumPy arrays named like the CSV columns,
            ``.gz`` (e.g. ``rec.csv.gz``) as gzip-compressed CSV, any other name as CSV.
            CSV cells may be double-quoted (RFC 4180), as may the header names.
        time_units: raw unit of the ``t`` column: ``"s"``, ``"ms"``, ``"us"`` or ``"ns"``.
        gyro_units: raw gyro unit, ``"rad/s"`` or ``"deg/s"``.
        accel_units: raw accelerometer unit, ``"m/s^2"`` or ``"g"`` (times
            :data:`STANDARD_GRAVITY`, not the site's ``g``: a datasheet's g is the standard
            one, and converting with the local value would scale the accelerometer by up to
            0.3 %).
        pressure_units: raw unit of a ``pressure`` column: ``"Pa"``, ``"kPa"``, ``"dbar"``
            or ``"bar"``; always absolute pressure.
        mag_units: raw unit of the ``mx, my, mz`` columns: ``"uT"``, ``"nT"`` or ``"gauss"``.
        columns: canonical name -> the file's column name, e.g. ``{"t": "Time (s)"}``; names
            not mapped are looked up as themselves.
        calibration: a :class:`Calibration`, a mapping or a JSON file path; applied after
            the unit conversion as ``(raw - offset) / scale``.
        rho: water density, kg/m^3, for pressure -> depth.
        p_atm: atmospheric pressure at the surface, Pa.
        g: the site's gravity, m/s^2 (pressure -> depth, and the unit checks).
        gap_factor: steps longer than this many nominal (median) steps are reported as gaps.
        stamps: how the time stamps are taken (:data:`jaxins.stamps.STAMP_MODES`):
            ``"auto"`` reads the samples on the regular clock the stamps scatter about,
            where they do (stamps taken on arrival or rounded to a coarse tick:
            :attr:`jaxins.stamps.StampClock.jittered`), and says so in a warning;
            ``"recorded"`` takes them as they are (and warns where they scatter);
            ``"regular"`` reads every stretch between gaps on its regular clock.

    Returns:
        An :class:`ImuRecord` (SI units, body axes).  ``depth = (p - p_atm) / (rho g)`` when
        the file has ``pressure`` but no ``depth``; empty/NaN depth or pressure cells become
        NaN (no measurement).  Every row of the file is a sample of the record.

    Raises:
        RecordError: one sentence, for a missing or unreadable file, a path that is not a
            regular file (FIFO, device, socket), a corrupt gzip file, an empty file, a
            missing column (listing the columns found), a non-numeric cell or a quoted cell
            holding a comma (file row counting the header as row 1, and column), a boolean
            ``.npz`` array, an empty/NaN/inf cell in ``t`` or an IMU column, time going
            backwards, fewer than 2 samples, a value that overflows when converted, or units
            that cannot be right: a nominal sample rate of 1 Hz or less or above 100 kHz
            (suggests a ``time_units`` that gives an IMU rate), a rest accelerometer
            magnitude near 1 (suggests ``accel_units="g"``), a gyro above 40 rad/s in at
            least 3 samples and 0.1 % of them, or a median |gyro| above 3 rad/s while |f|
            stays near g (suggests ``gyro_units="deg/s"``).  A few isolated absurd gyro
            samples are not taken as a unit problem; they are kept.
    """
    if time_units not in TIME_UNITS:
        raise RecordError(f"time units must be one of {', '.join(TIME_UNITS)}, not {time_units!r}.")
    if gyro_units not in GYRO_UNITS:
        raise RecordError(f"gyro units must be one of {', '.join(GYRO_UNITS)}, not {gyro_units!r}.")
    if accel_units not in ACCEL_UNITS:
        raise RecordError(
            f"accelerometer units must be one of {', '.join(ACCEL_UNITS)}, not {accel_units!r}."
        )
    if pressure_units not in PRESSURE_UNITS:
        raise RecordError(
            f"pressure units must be one of {', '.join(PRESSURE_UNITS)}, not {pressure_units!r}."
        )
    if mag_units not in MAG_UNITS:
        raise RecordError(
            f"magnetometer units must be one of {', '.join(MAG_UNITS)}, not {mag_units!r}."
        )
    for name, value in (("rho", rho), ("g", g)):
        if not (math.isfinite(value) and value > 0):
            raise RecordError(f"{name} must be a positive number, got {value!r}.")
    if not math.isfinite(p_atm):
        raise RecordError(f"p_atm must be a finite number, got {p_atm!r}.")
    if not (math.isfinite(gap_factor) and gap_factor > 1):
        raise RecordError(f"gap_factor must be a number above 1, got {gap_factor!r}.")
    if stamps not in STAMP_MODES:
        raise RecordError(f"stamps must be one of {', '.join(STAMP_MODES)}, not {stamps!r}.")
    mapping = dict(columns or {})
    unknown = sorted(set(mapping) - set(CANONICAL_COLUMNS))
    if unknown:
        raise RecordError(
            f"cannot map unknown column name(s) {', '.join(unknown)}; the canonical names are "
            f"{', '.join(CANONICAL_COLUMNS)}."
        )
    cal = Calibration.from_any(calibration) if calibration is not None else None

    p = Path(path)
    if not p.exists():
        raise RecordError(f"record file {p} not found.")
    if p.is_dir():
        raise RecordError(f"{p} is a folder, not a record file.")
    _refuse_non_regular(p, f"record {p}", "a CSV, .csv.gz or .npz file")
    table = _read_npz(p, mapping) if p.suffix.lower() == ".npz" else _read_csv(p, mapping)
    return _build(
        table,
        time_units=time_units,
        gyro_units=gyro_units,
        accel_units=accel_units,
        pressure_units=pressure_units,
        mag_units=mag_units,
        calibration=cal,
        rho=rho,
        p_atm=p_atm,
        g=g,
        gap_factor=gap_factor,
        stamps=stamps,
    )


def _resolve(
    names: list[str], mapping: Mapping[str, str], source: str
) -> tuple[dict[str, int], dict[str, str]]:
    """Indices (into ``names``) and message labels of the canonical columns present."""
    index: dict[str, int] = {}
    labels: dict[str, str] = {}
    for canon in CANONICAL_COLUMNS:
        wanted = mapping.get(canon, canon)
        if wanted in names:
            index[canon] = names.index(wanted)
            labels[canon] = canon if wanted == canon else f"{wanted!r} ({canon})"
        elif canon in mapping or canon in REQUIRED_COLUMNS:
            mapped = f"column {wanted!r} (mapped to {canon})" if canon in mapping else canon
            found = ", ".join(repr(n) for n in names) or "none"
            raise RecordError(
                f"{source} has no {'column ' if canon not in mapping else ''}{mapped}; "
                f"columns found: {found} (map a file column onto {canon} with "
                f"columns={{'{canon}': NAME}} or --column {canon}=NAME)."
            )
    return index, labels


_QUOTE, _COMMA, _NEWLINE = ord('"'), ord(","), ord("\n")
_GZIP_MAGIC = b"\x1f\x8b"


def _read_csv(path: Path, mapping: Mapping[str, str]) -> _Table:
    source = f"record {path}"
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise RecordError(f"cannot read {source}: {error.strerror or error}.") from None
    if path.name.lower().endswith(".gz"):
        raw = _gunzip(raw, source)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if not raw or raw.isspace():
        raise RecordError(f"{source} is empty.")
    if b"\r" in raw:
        raw = raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    lead = len(raw) - len(raw.lstrip(b" \t\n")) if raw[:1].isspace() else 0
    skipped = raw[:lead].count(b"\n")  # blank rows above the header
    end = raw.find(b"\n", lead)
    end = len(raw) if end < 0 else end
    head = raw[lead:end]
    stop = len(raw)
    while stop > end and raw[stop - 1] in b" \t\n":
        stop -= 1
    body = raw[end + 1 : stop]
    del raw
    first = skipped + 2  # file row (1-based) of the first data row
    try:
        header_text = head.decode("utf-8")
    except UnicodeDecodeError:
        raise RecordError(
            f"{source} is not a text CSV file (its first row is not UTF-8 text)."
        ) from None
    names = [n.strip() for n in next(csv.reader([header_text], skipinitialspace=True))]
    if _all_numbers(names):
        raise RecordError(
            f"{source} has no header row (its first row holds numbers); the first row must "
            f"name the columns, e.g. {','.join(REQUIRED_COLUMNS)}."
        )
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise RecordError(
            f"{source} names the column(s) {', '.join(map(repr, duplicated))} more than once "
            "in its header."
        )
    index, labels = _resolve(names, mapping, source)

    if not body:
        raise RecordError(f"{source} has a header row but no data rows; at least 2 are needed.")

    def where(i: int) -> str:
        return f"row {i + first}"

    wanted = list(index)
    cols = [index[c] for c in wanted]
    col_labels = [labels[c] for c in wanted]
    required = [c in REQUIRED_COLUMNS for c in wanted]
    if b'"' in body:
        unquoted = _strip_quotes(body, cols, col_labels, source, first)
        if unquoted is None:  # quoting the vectorised path does not follow: the csv module
            data = _read_rows(body, len(names), cols, col_labels, required, source, first)
            columns = {c: np.ascontiguousarray(data[:, j]) for j, c in enumerate(wanted)}
            return _Table(columns, labels, where, source)
        body = unquoted
    _check_cell_counts(body, len(names), source, first)

    # empty (or blank) cells of the optional columns are missing measurements: NaN
    converters = {j: _float_or_nan for j, needed in zip(cols, required, strict=True) if not needed}
    try:
        data = np.loadtxt(
            io.BytesIO(body),
            delimiter=",",
            comments=None,
            usecols=cols,
            converters=converters,
            ndmin=2,
            dtype=np.float64,
        )
    except ValueError:
        _locate_non_numeric(body, cols, col_labels, required, converters, source, first)
        raise RecordError(
            f"{source}: some cells of the columns {', '.join(col_labels)} could not be read as "
            "numbers."
        ) from None
    columns = {c: np.ascontiguousarray(data[:, j]) for j, c in enumerate(wanted)}
    return _Table(columns, labels, where, source)


def _gunzip(raw: bytes, source: str) -> bytes:
    """The decompressed bytes of a ``.gz`` file (an empty file stays empty)."""
    if not raw:
        return raw
    if not raw.startswith(_GZIP_MAGIC):
        raise RecordError(f"{source} is not gzip-compressed, though its name ends in .gz.")
    try:
        return gzip.decompress(raw)
    except (OSError, EOFError, zlib.error):
        raise RecordError(
            f"{source} is a truncated or corrupt gzip file, so it cannot be decompressed."
        ) from None


def _check_cell_counts(body: bytes, ncells: int, source: str, first: int) -> None:
    """Every row has as many cells as the header (vectorised over bytes, no quoting)."""
    buf = np.frombuffer(body, dtype=np.uint8)
    newlines = np.flatnonzero(buf == _NEWLINE)
    commas = np.flatnonzero(buf == _COMMA)
    cells = np.bincount(np.searchsorted(newlines, commas), minlength=newlines.size + 1) + 1
    ragged = np.flatnonzero(cells != ncells)
    if ragged.size:
        i = int(ragged[0])
        start = 0 if i == 0 else int(newlines[i - 1]) + 1
        end = int(newlines[i]) if i < newlines.size else buf.size
        if not body[start:end].strip():
            raise RecordError(f"{source}: row {i + first} is blank; remove blank rows.")
        raise RecordError(
            f"{source}: row {i + first} has {int(cells[i])} cells but the header names "
            f"{ncells} columns."
        )


def _neighbour(buf: np.ndarray, positions: np.ndarray, step: int) -> np.ndarray:
    """The nearest byte that is not a space or tab before (``step`` -1) or after (+1) each
    position; a newline beyond either end of ``buf``."""
    out = np.full(positions.size, _NEWLINE, dtype=np.uint8)
    pos = positions + step
    active = np.flatnonzero((pos >= 0) & (pos < buf.size))
    while active.size:
        byte = buf[pos[active]]
        blank = (byte == ord(" ")) | (byte == ord("\t"))
        out[active[~blank]] = byte[~blank]
        active = active[blank]
        pos[active] += step
        active = active[(pos[active] >= 0) & (pos[active] < buf.size)]
    return out


def _strip_quotes(
    body: bytes, cols: list[int], labels: list[str], source: str, first: int
) -> bytes | None:
    """``body`` without the double quotes around whole cells (vectorised over bytes).

    Handles the usual RFC 4180 output, where each quoted cell is one ``"..."`` pair between
    delimiters; returns None for anything else (quotes inside cells, escaped ``""``, cells
    over several lines), which the csv module then reads.  A quoted cell of a column that is
    read (``cols``) must not hold a comma; commas inside quoted cells of other columns are
    blanked out.
    """
    buf = np.frombuffer(body, dtype=np.uint8)
    newlines = np.flatnonzero(buf == _NEWLINE)
    quotes = np.flatnonzero(buf == _QUOTE)
    per_row = np.diff(np.concatenate([[0], np.searchsorted(quotes, newlines), [quotes.size]]))
    if np.any(per_row % 2):
        return None  # a row with an odd number of quotes
    delimiters = np.array([_COMMA, _NEWLINE], dtype=np.uint8)
    opened = np.isin(_neighbour(buf, quotes[0::2], -1), delimiters)
    closed = np.isin(_neighbour(buf, quotes[1::2], 1), delimiters)
    if not (opened.all() and closed.all()):
        return None  # a quote that does not open or close a whole cell
    commas = np.flatnonzero(buf == _COMMA)
    inside = np.searchsorted(quotes, commas) % 2 == 1
    out = buf
    if inside.any():
        inner, outer = commas[inside], commas[~inside]
        line = np.searchsorted(newlines, inner)
        line_start = np.concatenate([[0], newlines + 1])[line]
        column = np.searchsorted(outer, inner) - np.searchsorted(outer, line_start)
        read = np.flatnonzero(np.isin(column, cols))
        if read.size:
            k = int(read[0])
            opening = int(np.searchsorted(quotes, inner[k])) - 1
            cell = body[quotes[opening] : quotes[opening + 1] + 1].decode("utf-8", "replace")
            label = labels[cols.index(int(column[k]))]
            raise RecordError(_comma_message(f"{source}: row {int(line[k]) + first}", label, cell))
        out = buf.copy()
        out[inner] = ord(";")  # a comma inside a quoted cell of a column that is not read
    return out[out != _QUOTE].tobytes()


def _comma_message(where: str, label: str, cell: str) -> str:
    return (
        f"{where}, column {label} holds the quoted cell {cell}, which has a comma in it; "
        'write numbers with a decimal point and no thousands separator (1.5, not "1,5").'
    )


def _read_rows(
    body: bytes,
    ncells: int,
    cols: list[int],
    labels: list[str],
    required: list[bool],
    source: str,
    first: int,
) -> np.ndarray:
    """Parse ``body`` row by row with the csv module (the slow path, for quoting that
    :func:`_strip_quotes` does not handle); file rows name the first line of each record."""
    text = body.decode("utf-8", "replace")
    lines = text.split("\n")
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    rows: list[list[float]] = []
    start = 0  # lines read before the current record
    try:
        for cells in reader:
            row, spanned, text_row = start + first, reader.line_num - start, lines[start]
            start = reader.line_num
            if not cells or (len(cells) == 1 and not cells[0].strip()):
                raise RecordError(f"{source}: row {row} is blank; remove blank rows.")
            if len(cells) != ncells:
                hint = ""
                if spanned > 1:
                    hint = '; a double quote (") on it opens a cell that does not close on that row'
                elif '"' in text_row:
                    hint = '; check its double quotes (")'
                raise RecordError(
                    f"{source}: row {row} has {len(cells)} cells but the header names {ncells} "
                    f"columns{hint}."
                )
            values = []
            for j, label, needed in zip(cols, labels, required, strict=True):
                cell = cells[j].strip(" \t")
                if "," in cell:
                    raise RecordError(_comma_message(f"{source}: row {row}", label, f'"{cell}"'))
                if not cell and needed:
                    raise RecordError(
                        f"{source}: row {row}, column {label} is empty; time and IMU columns "
                        "need a finite number in every row."
                    )
                try:
                    values.append(_float_or_nan(cell))
                except ValueError:
                    raise RecordError(
                        f"{source}: row {row}, column {label} holds {cell!r}, which is not a "
                        "number."
                    ) from None
            rows.append(values)
    except csv.Error as error:
        raise RecordError(
            f"{source}: row {reader.line_num + first - 1} is not valid CSV ({error})."
        ) from None
    return np.array(rows, dtype=np.float64).reshape(len(rows), len(cols))


def _all_numbers(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def _float_or_nan(cell: str | bytes) -> float:
    """A cell of an optional column: empty or blank means no measurement (NaN).  Only plain
    ASCII numbers count, as for NumPy (``float`` would also take ``1_000`` or Arabic digits)."""
    if isinstance(cell, bytes):
        cell = cell.decode("latin-1")
    if not cell.strip():
        return math.nan
    if not cell.isascii() or "_" in cell:
        raise ValueError(cell)
    return float(cell)


def _locate_non_numeric(
    body: bytes,
    cols: list[int],
    labels: list[str],
    required: list[bool],
    converters: Mapping[int, Callable[[str], float]],
    source: str,
    first: int,
) -> None:
    """Raise for the first cell NumPy could not parse (only run after a parse failure).

    NumPy is the judge, so a cell it refuses is always found: blocks of rows of growing size
    are parsed again until one fails, the failing block is halved down to one row, and that
    row's columns are parsed one by one.  The work is about twice the rows up to the bad one.
    ``first`` is the file row (1-based) of the first line of ``body``.
    """
    buf = np.frombuffer(body, dtype=np.uint8)
    newlines = np.flatnonzero(buf == _NEWLINE)
    starts = np.concatenate([[0], newlines + 1])
    ends = np.append(newlines, len(body))
    n = starts.size

    def fails(lo: int, hi: int, usecols: list[int]) -> bool:
        try:
            np.loadtxt(
                io.BytesIO(body[starts[lo] : ends[hi - 1]]),
                delimiter=",",
                comments=None,
                usecols=usecols,
                converters={j: f for j, f in converters.items() if j in usecols},
                ndmin=2,
                dtype=np.float64,
            )
        except ValueError:
            return True
        return False

    lo, size = 0, 256
    while lo < n and not fails(lo, min(n, lo + size), cols):
        lo, size = lo + size, 2 * size
    if lo >= n:
        return
    hi = min(n, lo + size)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fails(lo, mid, cols):
            hi = mid
        else:
            lo = mid
    cells = body[starts[lo] : ends[lo]].decode("utf-8", "replace").split(",")
    for j, label, needed in zip(cols, labels, required, strict=True):
        if not fails(lo, lo + 1, [j]):
            continue
        cell = cells[j].strip(" \t")
        if not cell and needed:
            raise RecordError(
                f"{source}: row {lo + first}, column {label} is empty; time and IMU columns "
                "need a finite number in every row."
            )
        raise RecordError(
            f"{source}: row {lo + first}, column {label} holds {cell!r}, which is not a number."
        )


def _read_npz(path: Path, mapping: Mapping[str, str]) -> _Table:
    source = f"record {path}"
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except OSError as error:
        raise RecordError(f"cannot read {source}: {error.strerror or error}.") from None
    except (ValueError, EOFError) as error:
        if path.stat().st_size == 0:
            raise RecordError(f"{source} is empty.") from None
        raise RecordError(f"{source} is not a readable .npz file ({error}).") from None
    if not arrays:
        raise RecordError(f"{source} is empty (the archive holds no arrays).")
    names = list(arrays)
    index, labels = _resolve(names, mapping, source)
    columns: dict[str, np.ndarray] = {}
    for canon, i in index.items():
        arr = np.asarray(arrays[names[i]])
        if arr.ndim == 2 and 1 in arr.shape:
            arr = arr.reshape(-1)
        if arr.ndim != 1:
            raise RecordError(
                f"{source}: array {labels[canon]} has shape {arr.shape}; one value per sample "
                "(a 1-D array) is needed."
            )
        if arr.dtype.kind == "b":
            raise RecordError(
                f"{source}: array {labels[canon]} holds booleans (True/False), not numbers; "
                "store the channel as integers or floats."
            )
        if arr.dtype.kind not in "iuf":
            raise RecordError(
                f"{source}: array {labels[canon]} holds {arr.dtype} values, not numbers."
            )
        columns[canon] = arr.astype(np.float64)
    lengths = {c: a.size for c, a in columns.items()}
    if len(set(lengths.values())) > 1:
        detail = ", ".join(f"{labels[c]}: {n}" for c, n in lengths.items())
        raise RecordError(f"{source}: its arrays have different lengths ({detail}).")
    return _Table(columns, labels, lambda i: f"sample {i} (counting from 0)", source)


# --------------------------------------------------------------------------- validation


def _build(
    table: _Table,
    *,
    time_units: str,
    gyro_units: str,
    accel_units: str,
    pressure_units: str,
    mag_units: str,
    calibration: Calibration | None,
    rho: float,
    p_atm: float,
    g: float,
    gap_factor: float,
    stamps: str,
) -> ImuRecord:
    cols, labels, where, source = table.columns, table.labels, table.where, table.source
    t = cols["t"]
    n = t.size
    if n < 2:
        raise RecordError(f"{source} has {n} sample{'s' if n != 1 else ''}; at least 2 are needed.")

    imu = np.column_stack([cols[c] for c in REQUIRED_COLUMNS])
    finite = np.isfinite(imu)
    if not finite.all():
        row, col = np.unravel_index(int(np.argmin(finite.ravel())), finite.shape)
        canon = REQUIRED_COLUMNS[col]
        value = imu[row, col]
        what = "empty or NaN" if np.isnan(value) else f"{value}"
        raise RecordError(
            f"{source}: {where(int(row))}, column {labels[canon]} is {what}; time and IMU "
            "columns need a finite number in every row."
        )

    if time_units != "s":
        t = t * TIME_UNITS[time_units]
    steps = np.diff(t)
    backwards = np.flatnonzero(steps < 0)
    if backwards.size:
        k = int(backwards[0]) + 1
        raise RecordError(
            f"{source}: time goes backwards at {where(k)} (t = {t[k]:.9g} s after "
            f"{t[k - 1]:.9g} s on the row before)."
        )
    positive = steps[steps > 0]
    if positive.size == 0:
        raise RecordError(f"{source}: all {n} samples have the same time stamp {t[0]:.9g} s.")
    nominal = float(np.median(positive))
    _check_time_step(nominal, time_units, source)

    # absurd cells (1e308) may overflow below; they are reported as errors, never as warnings
    with np.errstate(over="ignore", invalid="ignore"):
        gyro = imu[:, 1:4] * GYRO_UNITS[gyro_units]
        accel = imu[:, 4:7] * (STANDARD_GRAVITY if accel_units == "g" else 1.0)
        if calibration is not None:
            gyro, accel = calibration.apply(gyro, accel)
        # the cells are finite; only a factor above 1 or a calibration can overflow them
        scaled = (
            (1, gyro, "rad/s", GYRO_UNITS[gyro_units] > 1),
            (4, accel, "m/s^2", accel_units == "g"),
        )
        for offset, values, unit, scaled_up in scaled:
            if not (scaled_up or calibration is not None):
                continue
            finite = np.isfinite(values)
            if not finite.all():
                row, col = np.unravel_index(int(np.argmin(finite.ravel())), finite.shape)
                canon = REQUIRED_COLUMNS[offset + col]
                raise RecordError(
                    f"{source}: {where(int(row))}, column {labels[canon]} reads "
                    f"{imu[row, offset + col]:.4g}, which overflows when converted to {unit}"
                    f"{' and calibrated' if calibration is not None else ''}."
                )
        _check_units(gyro, accel, gyro_units, accel_units, g, nominal, where, labels, source)

    warnings: list[str] = []
    depth = None
    if "depth" in cols or "pressure" in cols:
        use = "depth" if "depth" in cols else "pressure"
        values = cols[use]
        bad = np.flatnonzero(np.isinf(values))
        if bad.size:
            raise RecordError(
                f"{source}: {where(int(bad[0]))}, column {labels[use]} is {values[bad[0]]}; "
                "leave the cell empty where there is no measurement."
            )
        if use == "depth":
            depth = values.copy()
            if "pressure" in cols:
                warnings.append(
                    "both depth and pressure columns are present; depth is used and pressure "
                    "is ignored."
                )
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                depth = (values * PRESSURE_UNITS[pressure_units] - p_atm) / (rho * g)
            bad = np.flatnonzero(np.isinf(depth))
            if bad.size:
                raise RecordError(
                    f"{source}: {where(int(bad[0]))}, column {labels[use]} reads "
                    f"{values[bad[0]]:.4g}, which overflows when converted to Pa."
                )
        if not np.isfinite(depth).any():
            warnings.append(f"the {use} column has no measurements (every cell is empty).")
        above = _above_surface(depth, t, use, p_atm / (rho * g))
        if above:
            warnings.append(above)
    temp = cols["temp"].copy() if "temp" in cols else None
    mag = _magnetometer(cols, labels, where, source, mag_units)

    t, note = _clock(t, cols, stamps, gap_factor)
    if note:
        warnings.append(note)
    steps = np.diff(t)
    repeated = np.flatnonzero(steps == 0)
    if repeated.size:
        warnings.append(
            f"{repeated.size} sample{'s' if repeated.size != 1 else ''} repeat the previous "
            f"time stamp (dt = 0, first at {where(int(repeated[0]) + 1)}); they are kept as "
            "samples with a zero step, so integration does nothing over them while their "
            "measurement updates (tilt, depth) still happen."
        )
    gaps = np.flatnonzero(steps > gap_factor * nominal)
    if gaps.size:
        k = int(gaps[np.argmax(steps[gaps])])
        warnings.append(
            f"{gaps.size} gap{'s' if gaps.size != 1 else ''} longer than {gap_factor:g} nominal "
            f"steps ({gap_factor * nominal:.4g} s); the largest is {steps[k]:.4g} s, ending at "
            f"t = {t[k + 1]:.9g} s ({where(k + 1)}), and each is integrated as one long step."
        )
    return ImuRecord(
        t=t.copy(),
        gyro=np.ascontiguousarray(gyro),
        accel=np.ascontiguousarray(accel),
        depth=depth,
        temp=temp,
        mag=mag,
        source=str(source.removeprefix("record ")),
        warnings=tuple(warnings),
    )


#: a depth more than this above the surface (m; about 2σ of a 0.1 %-of-scale gauge) is not
#: a gauge's noise
ABOVE_SURFACE_M = 3.0


def _above_surface(depth: np.ndarray, t: np.ndarray, use: str, atmosphere_m: float) -> str:
    """A warning where the depth stays above the surface: a gauge (relative) pressure read as
    absolute reads one atmosphere (about 10 m) above it on deck; ``""`` otherwise."""
    # medians of blocks of 11 gauge samples: a gauge's noise at the surface (1.6 m) does not
    # put a block's median 3 m above it
    k = np.flatnonzero(np.isfinite(depth))
    blocks = k[: k.size // 11 * 11].reshape(-1, 11)
    if blocks.size == 0:
        return ""
    high = np.median(depth[blocks], axis=1) < -ABOVE_SURFACE_M
    if high.sum() < 2:
        return ""
    k = blocks[high].ravel()
    median = float(np.median(depth[k]))
    cause = (
        f"one atmosphere ({atmosphere_m:.3g} m) is what a gauge (relative) pressure read as "
        "absolute gives: if the pressure is relative to the atmosphere, read it with --p-atm 0"
        if use == "pressure" and abs(median + atmosphere_m) < 0.2 * atmosphere_m
        else f"a depth is positive down from the surface: check the {use} column's offset"
    )
    return (
        f"{k.size} depth samples read more than {ABOVE_SURFACE_M:g} m above the surface "
        f"(median {median:.3g} m, between t = {t[k[0]] - t[0]:.6g} and {t[k[-1]] - t[0]:.6g} s "
        f"from the first stamp); {cause}."
    )


def _clock(
    t: np.ndarray, cols: dict[str, np.ndarray], stamps: str, gap_factor: float
) -> tuple[np.ndarray, str]:
    """The stamps the record is read on (see :mod:`jaxins.stamps`), and a warning or ``""``."""
    if t.size < 3:
        return t, ""
    repeats = np.zeros(t.size, dtype=bool)  # a row that repeats the row before it exactly
    repeats[1:] = True
    for name in CANONICAL_COLUMNS:  # column by column: a long record's copy is not made
        if name in cols:
            c = cols[name]
            repeats[1:] &= (c[1:] == c[:-1]) | (np.isnan(c[1:]) & np.isnan(c[:-1]))
    found = stamp_clock(t, repeats=repeats, gap_factor=gap_factor)
    if stamps == "regular":
        return found.clock, (
            f"the samples are read on the regular clock of each stretch between gaps "
            f"({found.rate_hz:.6g} Hz; the stamps moved by {1e3 * found.scatter_rms:.3g} ms "
            f"RMS, {1e3 * found.scatter_max:.3g} ms at most)."
        )
    if not found.jittered:
        return t, ""
    if stamps == "recorded":
        return t, (
            f"{found.describe()}; they are taken as recorded, so each sample's interval, and "
            "the impact onset fitted to the intervals, moves with the stamps' error "
            "(--stamps auto reads the samples on the regular clock)."
        )
    return found.clock, (
        f"{found.describe()}: the samples are read on that clock (--stamps recorded takes "
        "them as they are)."
    )


def _magnetometer(
    cols: Mapping[str, np.ndarray],
    labels: Mapping[str, str],
    where: Callable[[int], str],
    source: str,
    mag_units: str,
) -> np.ndarray | None:
    """The magnetometer in µT (NaN where it has no sample), or None without one; one
    sentence for a partial set of columns, an infinite cell, a dead sensor or a magnitude no
    field on Earth has (naming the unit that would give one)."""
    present = [c for c in MAG_COLUMNS if c in cols]
    if not present:
        return None
    if len(present) < 3:
        missing = ", ".join(c for c in MAG_COLUMNS if c not in cols)
        raise RecordError(
            f"{source} has magnetometer column(s) {', '.join(present)} but not {missing}: "
            "give all three (mx, my, mz) or none."
        )
    raw = np.column_stack([cols[c] for c in MAG_COLUMNS])
    bad = np.argwhere(np.isinf(raw))
    if bad.size:
        row, col = (int(v) for v in bad[0])
        raise RecordError(
            f"{source}: {where(row)}, column {labels[MAG_COLUMNS[col]]} is {raw[row, col]}; "
            "leave the cell empty where there is no magnetometer sample."
        )
    rows = np.isfinite(raw).all(axis=1)
    if not rows.any():
        raise RecordError(
            f"{source}: the magnetometer columns have no sample (every cell is empty)."
        )
    with np.errstate(over="ignore", invalid="ignore"):
        mag = raw * MAG_UNITS[mag_units]
    norm = np.linalg.norm(mag[rows], axis=1)
    if not np.any(norm > 0):
        raise RecordError(
            f"{source}: the magnetometer reads zero on every axis throughout (a dead or "
            "unconnected sensor); drop its columns."
        )
    median = float(np.median(norm))
    lo, hi = _MAG_PLAUSIBLE_UT
    if not lo <= median <= hi:
        better = [u for u, f in MAG_UNITS.items() if lo <= median / MAG_UNITS[mag_units] * f <= hi]
        hint = f"; the file looks like {better[0]}: pass --mag-units {better[0]}" if better else ""
        raise RecordError(
            f"{source}: the magnetometer's median magnitude is {median:.4g} µT read as "
            f"{mag_units}, and the Earth's field is 22 to 67 µT{hint}."
        )
    return mag


def _check_time_step(nominal: float, time_units: str, source: str) -> None:
    """Reject a nominal step (s) no IMU has, naming the time unit that would give one."""
    if _STEP_MIN_S <= nominal < _STEP_MAX_S:
        return
    slow = nominal >= _STEP_MAX_S
    raw = nominal / TIME_UNITS[time_units]
    # the other units, nearest first: finer ones for a step too long, coarser for too short
    others = [u for u, f in TIME_UNITS.items() if (f < TIME_UNITS[time_units]) == slow]
    rates = {u: 1.0 / (raw * TIME_UNITS[u]) for u in (others if slow else others[::-1])}
    typical = [u for u, r in rates.items() if _TYPICAL_RATES_HZ[0] <= r <= _TYPICAL_RATES_HZ[1]]
    plausible = [u for u, r in rates.items() if _STEP_MIN_S <= 1.0 / r < _STEP_MAX_S]
    units = typical or plausible[:1]
    if units:
        looks = " or ".join(f"{_TIME_UNIT_NAMES[u]} ({_rate_text(rates[u])})" for u in units)
        fix = (
            f"they look to be in {looks}: read the file with time_units="
            + " or ".join(f"'{u}'" for u in units)
            + f" (command line: --time-units {' or '.join(units)})."
        )
    else:
        fix = (
            "give the unit of the t column with time_units (command line: --time-units), one "
            f"of {', '.join(TIME_UNITS)}."
        )
    limit = "at or below" if slow else "above"
    bound = _rate_text(1.0 / (_STEP_MAX_S if slow else _STEP_MIN_S))
    raise RecordError(
        f"{source}: the time stamps give a nominal sample rate of {_rate_text(1.0 / nominal)}, "
        f"a step of {nominal:.4g} s, {limit} {bound}, which no IMU has; {fix}"
    )


def _rate_text(rate: float) -> str:
    """``"100 Hz"``, ``"0.1 Hz"``, ``"2.5 kHz"``: a rate for a message (3 digits)."""
    for unit, scale in (("MHz", 1e6), ("kHz", 1e3)):
        if rate >= 0.9995 * scale:
            return f"{rate / scale:.3g} {unit}"
    return f"{rate:.3g} Hz"


def _quietest_window(values: np.ndarray, nominal_dt: float) -> slice:
    """The ~0.5 s window (at least 5 samples) of ``values`` with the smallest spread; windows
    holding an inf (an overflowed absurd cell) are never picked unless all do."""
    n = values.shape[0]
    w = int(np.clip(round(0.5 / nominal_dt), 5, 10_000)) if nominal_dt > 0 else 5
    w = min(w, n)
    m = n // w
    with np.errstate(over="ignore", invalid="ignore"):
        spread = values[: m * w].reshape(m, w).std(axis=1)
    k = int(np.argmin(np.where(np.isfinite(spread), spread, np.inf)))
    return slice(k * w, (k + 1) * w)


def _norms(v: np.ndarray) -> np.ndarray:
    """Row norms of an (n, 3) array (faster than ``np.linalg.norm(v, axis=1)``)."""
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def _check_units(
    gyro: np.ndarray,
    accel: np.ndarray,
    gyro_units: str,
    accel_units: str,
    g: float,
    nominal_dt: float,
    where: Callable[[int], str],
    labels: Mapping[str, str],
    source: str,
) -> None:
    """Reject accelerometer and gyro values that only make sense in other units.

    The checks use robust statistics (the quietest window, medians, a count of samples over
    the gyro limit), so a few absurd cells are not mistaken for wrong units.  Call it under
    ``np.errstate(over="ignore")``: norms of absurd cells overflow to inf.
    """
    a_norm = _norms(accel)
    # the 99th percentile, not the peak: one absurd cell must not hide a dead channel
    typical_peak = float(np.percentile(a_norm, 99.0))
    if typical_peak < _ACCEL_NEVER_GRAVITY * g:
        raise RecordError(
            f"{source}: the accelerometer magnitude stays below {typical_peak:.3g} m/s^2 "
            f"({typical_peak / g:.2g} g) in 99 % of the samples, so it never reads gravity: "
            "the accelerometer columns hold no specific force (a dead sensor, zeros, or a unit "
            "far from m/s^2 and g)."
        )
    rest = float(a_norm[_quietest_window(a_norm, nominal_dt)].mean())
    if accel_units == "m/s^2" and _ACCEL_REST_IN_G[0] <= rest <= _ACCEL_REST_IN_G[1]:
        raise RecordError(
            f"{source}: the accelerometer magnitude at rest is {rest:.3f} m/s^2, near 1 rather "
            f"than {g:.3g}, so the file looks to be in g: read it with accel_units='g' "
            "(command line: --accel-units g)."
        )
    if accel_units == "g" and _ACCEL_REST_G_IN_MS2[0] * g <= rest <= _ACCEL_REST_G_IN_MS2[1] * g:
        raise RecordError(
            f"{source}: the accelerometer magnitude at rest is {rest / g:.3f} g, near {g:.3g} "
            "rather than 1, so the file looks to be in m/s^2 already: read it with "
            "accel_units='m/s^2' (command line: --accel-units m/s^2)."
        )
    if gyro_units != "rad/s":
        return
    hint = "so the file looks to be in deg/s: read it with gyro_units='deg/s' (command line: "
    hint += "--gyro-units deg/s)."
    peak = np.abs(gyro)
    needed = max(_GYRO_UNIT_MIN_SAMPLES, math.ceil(_GYRO_UNIT_MIN_FRACTION * gyro.shape[0]))
    over = (
        np.flatnonzero((peak > _GYRO_MAX_RAD_S).any(axis=1)) if peak.max() > _GYRO_MAX_RAD_S else []
    )
    if len(over) >= needed:
        row = int(over[0])
        col = int(np.argmax(peak[row]))
        label = labels["gx gy gz".split()[col]]
        raise RecordError(
            f"{source}: {len(over)} samples of the gyro read above {_GYRO_MAX_RAD_S:g} rad/s, "
            f"beyond the range of any MEMS gyro (the first at {where(row)}, column {label}: "
            f"{gyro[row, col]:.4g} rad/s), {hint}"
        )
    static = np.median(np.abs(a_norm - g)) < 0.05 * g
    median_rate = float(np.median(_norms(gyro)))
    if static and median_rate > _GYRO_STATIC_MEDIAN_RAD_S:
        raise RecordError(
            f"{source}: the median gyro magnitude is {median_rate:.3g} rad/s while the "
            f"accelerometer reads about 1 g (a record mostly at rest), {hint}"
        )


# --------------------------------------------------------------------------- description


def _rest_quaternion(accel_mean: Float[np.ndarray, "3"]) -> np.ndarray:  # noqa: UP037
    """A body-to-navigation quaternion that puts the mean rest specific force on nav +z.

    At rest ``f_b = R^T [0, 0, g]``, so the body direction ``u = f_b / |f_b|`` is the
    navigation up axis.  The shortest-arc rotation taking ``u`` to ``e3`` is
    ``[1 + u_z, u × e3]`` normalised; heading is arbitrary (gravity does not fix it), which
    leaves inclination and spin, the third row of the pile's z-x-z matrix, unaffected.
    """
    u = accel_mean / np.linalg.norm(accel_mean)
    if 1.0 + u[2] < 1e-12:  # upside down: 180° about body x
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([1.0 + u[2], u[1], -u[0], 0.0])
    return q / np.linalg.norm(q)


def _stats(x: np.ndarray) -> dict[str, float | None]:
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None}
    with np.errstate(over="ignore", invalid="ignore"):  # an absurd sample (1e308) gives inf
        return {
            "mean": float(finite.mean()),
            "std": float(finite.std()),
            "min": float(finite.min()),
            "max": float(finite.max()),
        }


def describe(
    record: ImuRecord,
    *,
    long_axis: str = "z",
    g: float = 9.80665,
    gap_factor: float = 5.0,
    rest_window: float = 1.0,
) -> dict[str, Any]:
    """Facts about a record, as a JSON-ready dict (SI units; None where undefined).

    Keys: ``source``, ``samples``, ``duration_s``, ``t_start_s``, ``t_end_s``,
    ``sample_rate_hz`` (from the median positive step), ``dt_s`` (step statistics over the
    ``samples - 1`` steps), ``repeated_stamps`` (steps with dt = 0), ``gaps`` (steps over
    ``gap_factor`` nominal steps), ``depth`` (presence, measurements present and missing,
    range, m positive down), ``temp``, ``channels`` (mean/std/min/max of each of gx gy gz
    (rad/s), ax ay az (m/s^2) and, with a magnetometer, mx my mz (µT)), ``clipped`` (the
    channels that held their extreme value as a sensor clipped at its range does: samples and
    levels), ``rest`` (the first
    ``rest_window`` seconds: mean specific force and gyro, |f|/g, and the tilt from gravity
    for ``long_axis``: inclination θ and spin ψ in degrees, ψ None when θ is below 0.01°)
    and ``warnings``.
    """
    if long_axis not in LONG_AXES:
        raise RecordError(f"long axis must be one of {', '.join(LONG_AXES)}, not {long_axis!r}.")
    t, n = record.t, record.n
    steps = np.diff(t)
    positive = steps[steps > 0]
    nominal = float(np.median(positive)) if positive.size else math.nan

    depth: dict[str, Any] = {"present": record.depth is not None}
    if record.depth is not None:
        have = np.isfinite(record.depth)
        k = int(have.sum())
        depth.update(
            samples=k,
            missing=n - k,
            rate_hz=(k - 1) / record.duration if k > 1 and record.duration > 0 else None,
            first_m=float(record.depth[have][0]) if k else None,
            last_m=float(record.depth[have][-1]) if k else None,
            min_m=_stats(record.depth)["min"],
            max_m=_stats(record.depth)["max"],
        )
    temp: dict[str, Any] = {"present": record.temp is not None}
    if record.temp is not None:
        temp.update({f"{key}_c": v for key, v in _stats(record.temp).items()})

    channels = {}
    for i, axis in enumerate("xyz"):
        channels[f"g{axis}"] = {**_stats(record.gyro[:, i]), "unit": "rad/s"}
    for i, axis in enumerate("xyz"):
        channels[f"a{axis}"] = {**_stats(record.accel[:, i]), "unit": "m/s^2"}
    if record.mag is not None:
        for i, name in enumerate(MAG_COLUMNS):
            channels[name] = {**_stats(record.mag[:, i]), "unit": "uT"}

    in_rest = t <= t[0] + rest_window
    f_rest = record.accel[in_rest].mean(axis=0)
    w_rest = record.gyro[in_rest].mean(axis=0)
    norms = np.linalg.norm(record.accel[in_rest], axis=1)
    from jaxins import quaternion  # JAX only here: reading a record needs none

    q_rest = _rest_quaternion(f_rest)
    theta = float(quaternion.inclination(q_rest, long_axis))
    psi = float(quaternion.euler_from_quaternion(q_rest, long_axis)[2])
    rest = {
        "window_s": float(t[in_rest][-1] - t[0]),
        "samples": int(in_rest.sum()),
        "accel_mean_m_s2": f_rest.tolist(),
        "accel_norm_g": float(np.linalg.norm(f_rest) / g),
        "accel_norm_std_g": float(norms.std() / g),
        "gyro_mean_rad_s": w_rest.tolist(),
        "gyro_mean_deg_s": np.degrees(w_rest).tolist(),
        "looks_static": bool(abs(np.linalg.norm(f_rest) / g - 1) < 0.05 and norms.std() < 0.05 * g),
        "long_axis": long_axis,
        "inclination_deg": math.degrees(theta),
        "spin_deg": math.degrees(psi) if theta > math.radians(0.01) else None,
    }
    return {
        "source": record.source,
        "samples": n,
        "duration_s": record.duration,
        "t_start_s": float(t[0]),
        "t_end_s": float(t[-1]),
        "sample_rate_hz": 1.0 / nominal if positive.size else None,
        "dt_s": {
            "median": nominal if positive.size else None,
            "min": float(steps.min()),
            "max": float(steps.max()),
            "mean": float(steps.mean()),
            "std": float(steps.std()),
        },
        "repeated_stamps": int((steps == 0).sum()),
        "gaps": int((steps > gap_factor * nominal).sum()) if positive.size else 0,
        "depth": depth,
        "temp": temp,
        "channels": channels,
        "clipped": _clipped(record),
        "rest": rest,
        "warnings": list(record.warnings),
    }


def _clipped(record: ImuRecord) -> dict[str, dict[str, Any]]:
    """Per channel that held its extreme value as a clipped sensor does
    (:func:`jaxins.clipping.clip_levels`, range found from the data): the samples at it and
    the levels, in the channel's unit."""
    from jaxins import clipping

    out = {}
    for prefix, x in (("g", record.gyro), ("a", record.accel)):
        levels = clipping.clip_levels(x)
        mask = levels.mask(x)
        for i in levels.axes:
            out[f"{prefix}{'xyz'[i]}"] = {
                "samples": int(mask[:, i].sum()),
                "levels": [float(v) for v in (levels.low[i], levels.high[i]) if math.isfinite(v)],
            }
    return out
