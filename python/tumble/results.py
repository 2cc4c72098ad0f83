"""Results on disk: a run's folder and a sweep's folder as pandas tables."""

import json
from dataclasses import dataclass, field
from pathlib import Path


def _pandas(what):
    try:
        import pandas as pd
    except ImportError as e:
        raise ImportError(f"{what} returns pandas DataFrames: pip install pandas") from e
    return pd


def _csv(pd, path):
    # The files hold doubles in shortest round-trip form. Before pandas 3 the default parser
    # can be one unit in the last place off and the round-trip one is exact; from pandas 3
    # on the default is exact (and the option deprecated).
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


# The tables an observer writes, by file stem (see the README's Outputs section).
TABLES = ("contact_angles", "spectrum", "density_correlation")


@dataclass
class Run:
    """A run's results, as ``load_run`` reads them."""

    #: The output folder.
    dir: Path
    #: ``timeseries.csv``: one row per sample.
    timeseries: "object"
    #: ``summary.json`` (None for a run not finished: stopped, failed or still going).
    summary: "dict | None"
    #: The observers' tables by name (``contact_angles``, ``spectrum``,
    #: ``density_correlation``), those the run wrote.
    tables: dict = field(default_factory=dict)
    #: ``scene.resolved.ron``: the scene with every default filled in.
    scene: "str | None" = None
    #: ``error.txt`` of a failed run.
    error: "str | None" = None

    @property
    def estimates(self):
        """The steady-state estimates of the summary: name -> {mean, error, samples}."""
        return (self.summary or {}).get("steady_state", {}).get("estimates", {})


def load_run(outdir):
    """Reads a run's output folder: the time series as a DataFrame (values bit for bit those
    of the file), the summary as a dict, the observer tables as DataFrames."""
    pd = _pandas("load_run")
    d = Path(outdir)
    ts_path = d / "timeseries.csv"
    if not ts_path.is_file():
        raise FileNotFoundError(
            f"{d} holds no run (no timeseries.csv): give the output folder of a `tumble run`"
        )
    summary_path = d / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
    tables = {name: _csv(pd, d / f"{name}.csv") for name in TABLES if (d / f"{name}.csv").is_file()}
    scene = d / "scene.resolved.ron"
    error = d / "error.txt"
    return Run(
        dir=d,
        timeseries=_csv(pd, ts_path),
        summary=summary,
        tables=tables,
        scene=scene.read_text() if scene.is_file() else None,
        error=error.read_text() if error.is_file() else None,
    )


@dataclass
class Sweep:
    """A sweep's results, as ``load_sweep`` reads them."""

    #: The sweep's folder.
    dir: Path
    #: ``results.csv``: one row per point (parameters, estimates with errors, status).
    results: "object"
    #: ``results-combined.csv``: the done points grouped over seeds (None if not written).
    combined: "object | None"
    #: ``sweep.json``: the axes and every point (index, key, values, folder).
    sweep: "dict | None"
    #: ``figures/fits.json``, if the sweep's figures were drawn with fits.
    fits: "dict | None" = None

    def run(self, key_or_index):
        """The ``Run`` of one point, by its key or index."""
        rows = self.results
        if isinstance(key_or_index, int):
            row = rows[rows["index"] == key_or_index]
        else:
            row = rows[rows["key"] == key_or_index]
        if len(row) != 1:
            raise KeyError(f"no point {key_or_index!r} in {self.dir}")
        folder = Path(row["dir"].iloc[0])
        return load_run(folder if folder.is_absolute() or folder.exists() else self.dir / folder)


def load_sweep(outdir):
    """Reads a sweep's output folder (what ``tumble sweep`` or ``--collect`` wrote)."""
    pd = _pandas("load_sweep")
    d = Path(outdir)
    results = d / "results.csv"
    if not results.is_file():
        raise FileNotFoundError(
            f"{d} holds no sweep results (no results.csv): run `tumble sweep SCENE.ron` or "
            f"`tumble sweep SCENE.ron --collect`"
        )
    combined = d / "results-combined.csv"
    sweep = d / "sweep.json"
    fits = d / "figures" / "fits.json"
    return Sweep(
        dir=d,
        results=_csv(pd, results),
        combined=_csv(pd, combined) if combined.is_file() else None,
        sweep=json.loads(sweep.read_text()) if sweep.is_file() else None,
        fits=json.loads(fits.read_text()) if fits.is_file() else None,
    )
