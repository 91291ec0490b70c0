"""The cache of finished runs and the results table.

Cache: one JSON file per finished run, ``<cache>/<key>.json``, written atomically (a
temporary file renamed) the moment the result arrives, so an interrupted campaign keeps every
finished run and a rerun skips them; the key (:func:`~quad_mpc.tools.campaign.sample.run_key`)
is the hash of the resolved scenario and the code revision.

Table: one row per run, sorted by run id, columns in this order

=====================  ========  ==========================================================
column                 type      meaning
=====================  ========  ==========================================================
run_id                 string    ``g<grid point>-s<sample>`` (``campaign run --only``)
grid_index, sample     int64     position in the grid, sample number
seed                   int64     the run scenario's seed
key                    string    cache key (resolved scenario + code revision)
param.<path>           varies    one per varied path: float64, int64, bool or string
                                 (lists and mappings as JSON text)
rmse_x, rmse_y, rmse_z float64   RMSE per axis [m]
nrmse_x ... nrmse_z    float64   RMSE / RMS(reference) x 100 [%] (the headline)
max_tilt_deg           float64   largest tilt [deg]
max_error_m            float64   largest 3-D position error [m]
final_error_m          float64   3-D error at the end [m]
saturation_fraction    float64   control steps with an input at a bound (0..1)
verdict                string    ok / degraded / lost (quad_mpc.analysis.verdict)
failed                 bool      verdict in the campaign's ``failure`` levels
reasons                string    why the verdict is not ok ("; "-joined)
error                  string    why the run did not complete ("" if it did)
wall_time              float64   wall time of the run [s]
sim_time               float64   simulated time [s]
=====================  ========  ==========================================================
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa

from quad_mpc.scenario import plain
from quad_mpc.tools.campaign.sample import Run

__all__ = ["Cache", "METRICS", "build_table", "read_table", "write_table"]

#: Metric columns, in table order, with their Arrow types.
METRICS: dict[str, pa.DataType] = {
    **{f"rmse_{a}": pa.float64() for a in "xyz"},
    **{f"nrmse_{a}": pa.float64() for a in "xyz"},
    "max_tilt_deg": pa.float64(), "max_error_m": pa.float64(), "final_error_m": pa.float64(),
    "saturation_fraction": pa.float64(), "verdict": pa.string(), "failed": pa.bool_(),
    "reasons": pa.string(), "error": pa.string(), "wall_time": pa.float64(),
    "sim_time": pa.float64(),
}
_ID = {"run_id": pa.string(), "grid_index": pa.int64(), "sample": pa.int64(),
       "seed": pa.int64(), "key": pa.string()}


class Cache:
    """Finished runs by key in a folder (created on first write)."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        try:
            return json.loads(self.path(key).read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return None  # a damaged entry is run again

    def put(self, key: str, result: dict[str, Any]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=f".{key}.", suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(plain(result), f, sort_keys=True)
        os.replace(tmp, self.path(key))

    def keys(self) -> set[str]:
        return {p.stem for p in self.folder.glob("*.json")} if self.folder.is_dir() else set()


def _param_type(values: list[Any]) -> tuple[pa.DataType, list[Any]]:
    """Arrow type and converted values of one param.<path> column."""
    if all(isinstance(v, bool) for v in values):
        return pa.bool_(), values
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64(), values
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pa.float64(), [float(v) for v in values]
    if all(isinstance(v, str) for v in values):
        return pa.string(), values
    return pa.string(), [json.dumps(plain(v), sort_keys=True) for v in values]


def _float(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if not math.isnan(v) else None


def build_table(runs: Iterable[Run], results: dict[str, dict[str, Any]],
                failure: Iterable[str]) -> pa.Table:
    """The results table (module docstring) of the runs that have a result."""
    failure = set(failure)
    done = sorted((r for r in runs if r.key in results), key=lambda r: (r.grid_index, r.sample))
    cols: dict[str, tuple[pa.DataType, list]] = {
        name: (t, [getattr(r, name) for r in done]) for name, t in _ID.items()}
    paths = list(dict.fromkeys(p for r in done for p in r.params))
    for p in paths:
        cols[f"param.{p}"] = _param_type([r.params.get(p) for r in done])
    for name, t in METRICS.items():
        if name == "failed":
            vals = [results[r.key]["verdict"] in failure for r in done]
        elif t == pa.string():
            vals = [str(results[r.key].get(name) or "") for r in done]
        else:
            vals = [_float(results[r.key].get(name)) for r in done]
        cols[name] = (t, vals)
    schema = pa.schema([(k, t) for k, (t, _) in cols.items()])
    return pa.table({k: pa.array(v, type=t) for k, (t, v) in cols.items()}, schema=schema)


def write_table(table: pa.Table, path: str | os.PathLike[str]) -> Path:
    """Parquet (``.parquet``) or CSV (``.csv``) by the file's extension."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if p.suffix == ".csv":
        import pyarrow.csv as pcsv

        pcsv.write_csv(table, p)
    else:
        import pyarrow.parquet as pq

        pq.write_table(table, p)
    return p


def read_table(path: str | os.PathLike[str]) -> pa.Table:
    p = Path(path)
    if p.suffix == ".csv":
        import pyarrow.csv as pcsv

        return pcsv.read_csv(p)
    import pyarrow.parquet as pq

    return pq.read_table(p)
