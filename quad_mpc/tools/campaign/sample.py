"""Campaign file -> the list of runs: grid points x seeded random samples, every run's
scenario built and validated before any run starts.

Seeding: sample j draws from ``numpy.random.default_rng([campaign.seed, j])``, first the run's
scenario seed (plant and sensor noise), then each random parameter in sorted path order. So a
draw depends only on (seed, j, the distributions), not on the order of the file, the grid
point or the machine; and every grid point sees the same draws (common random numbers: the
paper and fast configurations meet the same vehicles, which makes their difference sharper).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quad_mpc.scenario import Scenario, plain
from quad_mpc.tools.campaign.spec import (CampaignFile, Distribution, check_path,
                                          resolve_base, resolved_mapping, set_path)
from quad_sim.errors import ConfigError, QuadError

__all__ = ["Run", "code_revision", "draw", "expand", "run_key"]


@dataclass(frozen=True)
class Run:
    """One run of a campaign.

    Attributes
    ----------
    run_id : str
        ``g<grid point>-s<sample>``, stable for a given file (``--only`` takes it).
    grid_index, sample : int
        Position in the grid (file order, last axis fastest) and sample number.
    seed : int
        The scenario's ``seed`` (plant and sensor randomness).
    params : dict
        Varied path -> value of this run (grid and random; lists kept as lists).
    mapping : dict
        The run's scenario as a plain mapping for :meth:`Scenario.from_mapping`.
    key : str
        Cache key (:func:`run_key`).
    """

    run_id: str
    grid_index: int
    sample: int
    seed: int
    params: dict[str, Any] = field(default_factory=dict)
    mapping: dict[str, Any] = field(default_factory=dict)
    key: str = ""


def draw(dist: Distribution, rng: np.random.Generator) -> Any:
    """One value of ``dist`` (a list with ``size``/``repeat``); plain Python types."""
    def one() -> Any:
        kind = dist.kind
        if kind == "uniform":
            v = rng.uniform(*dist.uniform)
        elif kind == "loguniform":
            lo, hi = np.log(dist.loguniform)
            v = np.exp(rng.uniform(lo, hi))
        elif kind == "normal":
            v = rng.normal(*dist.normal)
        elif kind == "integers":
            return int(rng.integers(dist.integers[0], dist.integers[1] + 1))
        else:
            return copy.deepcopy(dist.choice[int(rng.integers(len(dist.choice)))])
        if dist.clip is not None:
            v = np.clip(v, *dist.clip)
        return float(v)

    if dist.size is not None:
        return [one() for _ in range(dist.size)]
    if dist.repeat is not None:
        return [one()] * dist.repeat
    return one()


#: Modules of this package that never change a run's result (they read, plan or present).
_PRESENTATION = {"__init__.py", "__main__.py", "cli.py", "report.py", "results.py", "sample.py",
                 "spec.py"}


def _source_files() -> list[Path]:
    root = Path(__file__).resolve().parents[3]
    here = Path(__file__).resolve().parent
    files = []
    for pkg in ("quad_mpc", "quad_sim"):
        files += sorted(f for f in (root / pkg).rglob("*.py")
                        if not (f.parent == here and f.name in _PRESENTATION))
    return files


_CODE: list[str] = []


def code_revision() -> str:
    """Content hash of the code that computes a run (every .py of quad_mpc and quad_sim but
    the campaign's own planning and reporting modules).

    The git revision alone would miss uncommitted edits and is unknown in an installed copy;
    the presets in config/ enter through the resolved scenario instead.
    """
    if not _CODE:
        h = hashlib.sha256()
        for f in _source_files():
            if "__pycache__" in f.parts:
                continue
            h.update(f.name.encode())
            h.update(f.read_bytes())
        _CODE.append(h.hexdigest()[:16])
    return _CODE[0]


def run_key(resolved: dict[str, Any], ros: bool, code: str) -> str:
    """Cache key of a run: SHA-256 of its resolved scenario (without name and description,
    which do not change a number), the execution path and the code revision."""
    body = {k: v for k, v in resolved.items() if k not in ("name", "description")}
    text = json.dumps({"scenario": plain(body), "path": "ros" if ros else "in-process",
                       "code": code}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def expand(campaign: CampaignFile, path: Path, ros: bool = False) -> list[Run]:
    """Every run of ``campaign``, validated (paths, values, the built scenarios).

    Raises
    ------
    ConfigError
        An unknown path (naming the closest valid one), or a run whose scenario is invalid
        (naming the run and its parameters), before any run starts.
    """
    base = resolve_base(campaign, path)
    base_res = resolved_mapping(base, f"{campaign.name}: base scenario")
    for p, value in campaign.overrides.items():
        check_path(base_res, p, "overrides")
        set_path(base, base_res, p, value)
    base_res = resolved_mapping(base, f"{campaign.name}: base scenario with overrides")
    grid = campaign.grid_values()
    for p in grid:
        check_path(base_res, p, "grid")
    points = list(itertools.product(*grid.values())) or [()]
    random_paths = sorted(campaign.random)
    draws = []
    for j in range(campaign.samples):
        rng = np.random.default_rng([campaign.seed, j])
        seed = int(rng.integers(2**31 - 1))
        draws.append((seed, {p: draw(campaign.random[p], rng) for p in random_paths}))
    width_g, width_s = len(str(len(points) - 1)), len(str(campaign.samples - 1))
    code = code_revision()
    runs = []
    for g, values in enumerate(points):
        point = copy.deepcopy(base)
        for p, v in zip(grid, values):
            set_path(point, base_res, p, v)
        point_res = resolved_mapping(point, f"grid point {g} {dict(zip(grid, values))}")
        for p in random_paths:  # a grid axis may create what a random path indexes
            check_path(point_res, p, f"random (grid point {g})")
        for j, (seed, drawn) in enumerate(draws):
            run_id = f"g{g:0{width_g}d}-s{j:0{width_s}d}"
            m = copy.deepcopy(point)
            for p, v in drawn.items():
                set_path(m, point_res, p, v)
            if "seed" not in grid and "seed" not in drawn:
                m["seed"] = seed
            m["name"] = f"{campaign.name}.{run_id}"
            params = {**dict(zip(grid, values)), **drawn}
            m["description"] = run_description(campaign, run_id, point, params)
            try:
                resolved = Scenario.from_mapping(m).to_mapping()
            except QuadError as exc:
                raise ConfigError(f"run {run_id} {plain(params)}: {exc}") from None
            runs.append(Run(run_id, g, j, int(m["seed"]), params, m,
                            run_key(resolved, ros, code)))
    return runs


def run_description(campaign: CampaignFile, run_id: str, point: dict[str, Any],
                    params: dict[str, Any]) -> str:
    """The description of a run's scenario: its campaign, run, controller preset and
    parameters (the base file's own description may name another configuration).

    Examples
    --------
    >>> from quad_mpc.tools.campaign.spec import CampaignFile
    >>> c = CampaignFile(name="sweep", base="circle")
    >>> run_description(c, "g1-s0", {"controller": {"preset": "fast"}}, {"mpc.N": 20})
    'campaign sweep, run g1-s0: controller preset fast; mpc.N=20'
    """
    preset = (point.get("controller") or {}).get("preset") if isinstance(
        point.get("controller"), dict) else None
    parts = [f"controller preset {preset}"] if preset else []
    parts.append(", ".join(f"{k}={json.dumps(plain(v))}" if not isinstance(v, (int, float))
                           else f"{k}={v:g}" for k, v in params.items()) or "no parameters")
    return f"campaign {campaign.name}, run {run_id}: " + "; ".join(parts)

