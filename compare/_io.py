"""Readers for the tables of DESIGN section 7: simulation runs and sweeps, processed experiments.

compare reads files, not the other packages' objects, so a user can feed it
tables written by anything that honours the column names.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from acquisition import PHI_COLUMNS, TAPS_COLUMNS, InputError, image_stem

__all__ = [
    "SIM_COLUMNS",
    "EXP_COLUMNS",
    "SimulationData",
    "ExperimentData",
    "load_simulation",
    "load_experiment",
    "load_run",
]

SIM_COLUMNS = TAPS_COLUMNS
"""Columns a simulation ``taps.csv`` (and a sweep's ``sweep.csv``) must have."""

WALL_COLUMNS = ("floor_fy", "left_fy", "right_fy")
"""Optional columns of ``taps.csv``: the vertical force of the floor and of each side wall
on the bed, [m g]; where present, ``wall_support`` is derived from them."""

EXP_COLUMNS = ("run", "tap", "image", "gamma", "nu", "phi", "status")
"""Columns of a processed experiment's ``phi.csv`` that compare reads."""


@dataclass(frozen=True)
class SimulationData:
    """The taps of a simulation sweep or run folder.

    Attributes
    ----------
    source : Path
        The folder read.
    kind : str
        ``"sweep"`` or ``"run"``.
    taps : pandas.DataFrame
        One row per tap with the `SIM_COLUMNS` plus ``run`` (task name),
        ``replica`` (independent run index), ``measured`` (bool; False for
        equilibration taps) and ``Tr_Sigma = Sigma_xx + Sigma_yy`` [m g d];
        where the table has the `WALL_COLUMNS`, also ``wall_support``: the
        share of the bed's weight held up by the side walls' friction,
        ``(left_fy + right_fy) / (floor_fy + left_fy + right_fy)``
        (dimensionless; negative when the walls push the bed down).
        nu in sqrt(g/d), Sigma in m g d, sigma in m g / d.
    meta : dict
        ``sweep.json`` or ``run.json`` (empty when absent).
    """

    source: Path
    kind: str
    taps: pd.DataFrame
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ExperimentData:
    """The usable taps of a processed experiment folder.

    Attributes
    ----------
    source : Path
        The folder read.
    taps : pandas.DataFrame
        Rows of ``phi.csv`` whose status is ``"ok"`` and whose gamma, nu and
        phi are finite; nu in Hz, gamma dimensionless.
    n_rows : int
        Rows in ``phi.csv``.
    n_rejected : int
        Rows left out (status not ok, or missing gamma/nu/phi).
    rejected : dict
        Why they were left out: ``status -> rows`` for rows whose status is
        not ok (``warning``, ``error``, ...), and ``"no gamma/nu/phi" -> rows``
        for ok rows without those numbers; the counts add up to ``n_rejected``.
    thumbnails : dict
        ``run -> Path`` of one overlay photo per run, where one exists
        (``overlays/<run>/<image stem>.png``).
    meta : dict
        ``process.json`` (empty when absent).
    """

    source: Path
    taps: pd.DataFrame
    n_rows: int
    n_rejected: int
    rejected: dict = field(default_factory=dict)
    thumbnails: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)


def _read_csv(path, required):
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(path, None, f"a readable CSV table with a header row ({err})") from err
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise InputError(path, missing[0],
                         f"a column named {missing[0]!r} (required: {', '.join(required)})")
    return df


def _read_json(path):
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise InputError(path, None, f"a JSON object ({err})") from err


def _as_bool(series, path, name):
    if series.dtype == bool:
        return series
    text = series.astype(str).str.strip().str.lower()
    truth = {"true": True, "1": True, "1.0": True, "false": False, "0": False, "0.0": False}
    bad = ~text.isin(list(truth))
    if bad.any():
        raise InputError(path, name, f"true/false values, got {series[bad].iloc[0]!r}")
    return text.map(truth).astype(bool)


def _numeric(df, path, columns):
    for c in columns:
        if not pd.api.types.is_numeric_dtype(df[c]):
            values = pd.to_numeric(df[c], errors="coerce")
            bad = values.isna() & df[c].notna()
            if bad.any():
                raise InputError(path, c, f"numbers, got {df[c][bad].iloc[0]!r}")
            df[c] = values
    return df


def load_simulation(directory):
    """Read a simulation sweep folder (``sweep.csv``) or run folder (``taps.csv``).

    Parameters
    ----------
    directory : path-like
        A sweep folder or a single run folder.

    Returns
    -------
    SimulationData

    Raises
    ------
    acquisition.InputError
        When neither table is there, or a required column is missing.
    """
    directory = Path(directory)
    sweep, taps = directory / "sweep.csv", directory / "taps.csv"
    if sweep.exists():
        path, kind = sweep, "sweep"
        df = _read_csv(path, ("run", "replica", "measured") + SIM_COLUMNS)
        meta = _read_json(directory / "sweep.json")
        df["measured"] = _as_bool(df["measured"], path, "measured")
    elif taps.exists():
        path, kind = taps, "run"
        df = _read_csv(path, SIM_COLUMNS)
        meta = _read_json(directory / "run.json")
        df.insert(0, "run", directory.name)
        df.insert(1, "replica", 0)
        df.insert(2, "measured", True)
    else:
        raise InputError(directory, "sweep.csv",
                         "a simulation sweep folder (sweep.csv) or run folder (taps.csv)")
    df = _numeric(df, path, [c for c in SIM_COLUMNS if c != "settled"])
    df["settled"] = _as_bool(df["settled"], path, "settled")
    df["run"] = df["run"].astype(str)
    df["Tr_Sigma"] = df["Sigma_xx"] + df["Sigma_yy"]
    if all(c in df.columns for c in WALL_COLUMNS):
        df = _numeric(df, path, list(WALL_COLUMNS))
        walls = df["left_fy"] + df["right_fy"]
        df["wall_support"] = walls / (walls + df["floor_fy"])
    df = df.sort_values(["run", "replica", "tap"], kind="stable").reset_index(drop=True)
    return SimulationData(directory, kind, df, meta)


def _thumbnails(directory, taps):
    """Run -> overlay picture, keyed by run and file as tapbed process writes them.

    ``overlays/<run>/<image stem>.png`` of the run's last usable photo that
    has one, else of any of its photos. Runs share photo names
    (``tap_000016.png`` is in every run), so a name alone finds nothing.
    """
    thumbs = {}
    for run, rows in taps.groupby("run", sort=True):
        folder = directory / "overlays" / str(run)
        if not folder.is_dir():
            continue
        named = [folder / f"{image_stem(image)}.png" for image in rows["image"]]
        hit = next((p for p in reversed(named) if p.is_file()), None)
        if hit is None:
            hit = next(iter(sorted(folder.glob("*.png"))), None)
        if hit is not None:
            thumbs[str(run)] = hit
    return thumbs


def load_experiment(directory):
    """Read a processed experiment folder (``phi.csv``, ``overlays/``).

    Parameters
    ----------
    directory : path-like
        The output folder of ``tapbed process``.

    Returns
    -------
    ExperimentData

    Raises
    ------
    acquisition.InputError
        When ``phi.csv`` or a required column is missing.
    """
    directory = Path(directory)
    path = directory / "phi.csv"
    if not path.exists():
        raise InputError(directory, "phi.csv", "a processed experiment folder with phi.csv "
                                               "(the output of tapbed process)")
    df = _read_csv(path, EXP_COLUMNS)
    df = _numeric(df, path, ["tap"])
    df["run"] = df["run"].astype(str)
    for c in ("gamma", "nu", "phi"):
        df[c] = pd.to_numeric(df[c], errors="coerce")
    status = df["status"].astype(str).str.strip().str.lower()
    numbers = np.isfinite(df[["gamma", "nu", "phi"]]).all(axis=1)
    ok = (status == "ok") & numbers
    reasons = status.where(status != "ok", "no gamma/nu/phi")[~ok]
    rejected = {reason: int(count) for reason, count in reasons.value_counts().sort_index().items()}
    good = df[ok].sort_values(["run", "tap"], kind="stable").reset_index(drop=True)
    return ExperimentData(directory, good, len(df), int((~ok).sum()), rejected,
                          _thumbnails(directory, good), _read_json(directory / "process.json"))


def load_run(path):
    """One run's tap table as a DataFrame, every row kept, with the contract's columns.

    Parameters
    ----------
    path : path-like
        A ``phi.csv`` or ``taps.csv`` file, or a folder holding one: the
        output of ``tapbed process`` / ``tapbed watch`` (``phi.csv``) or of
        ``tapbed simulate`` (``taps.csv``).

    Returns
    -------
    pandas.DataFrame
        The table's rows in file order. A ``phi.csv`` gives the
        `acquisition.PHI_COLUMNS` it has first (``run``, ``tap``, ``image``,
        ``gamma``, ``nu``, ``phi``, ``status`` are required; ``phi`` is NaN
        for a photo that gave none), a ``taps.csv`` the
        `acquisition.TAPS_COLUMNS`; other columns follow. Pass the ``phi``
        column to `steady_state` for the steady mean and its error.

    Raises
    ------
    acquisition.InputError
        When there is no such table or a required column is missing.
    """
    path = Path(path)
    if path.is_dir():
        found = [path / name for name in ("phi.csv", "taps.csv") if (path / name).is_file()]
        if not found:
            raise InputError(path, "phi.csv", "a run folder with phi.csv (tapbed process) or "
                                              "taps.csv (tapbed simulate)")
        path = found[0]
    if not path.is_file():
        raise InputError(path, None, "a phi.csv or taps.csv table")
    if path.name == "taps.csv":
        df = _numeric(_read_csv(path, SIM_COLUMNS), path, [c for c in SIM_COLUMNS
                                                            if c != "settled"])
        df["settled"] = _as_bool(df["settled"], path, "settled")
        contract = SIM_COLUMNS
    else:
        df = _numeric(_read_csv(path, EXP_COLUMNS), path, ["tap"])
        for c in ("gamma", "nu", "phi"):
            df[c] = pd.to_numeric(df[c], errors="coerce")
        contract = PHI_COLUMNS
    first = [c for c in contract if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]
