"""The rerun recording of a fit: each log's signals beside the default and the fitted model's predictions.

Through the common logger (:func:`vllsa_gym.envs.rerun_log.log_series`), per log ``k`` and source::

    sysid/log<k>/logged/plots/<group>/<signal>    what the leg answered
    sysid/log<k>/default/plots/<group>/<signal>   the default plant's prediction (NaN: not predicted)
    sysid/log<k>/fitted/plots/<group>/<signal>    the fitted plant's

on the timelines ``sim_time`` (the leg's clock, tick × 1 ms [s]) and ``tick``; the blueprint puts the
three sources of one plot group (joint angles, joint rates, slider position, currents) into one view, a
tab per log. The predictions are those of the report's plots (:func:`~vllsa_gym.sysid.predict.predict`;
the joints over the flight windows only, with the fitted rail velocities).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vllsa_gym.envs import rerun_log
from vllsa_gym.sysid.deploy_log import SIGNALS
from vllsa_gym.sysid.fit import FitResult
from vllsa_gym.sysid.predict import RunData, predict

ROOT = "sysid"
"""Entity root of the recording."""
SOURCES = {"logged": " (logged)", "default": " (default model)", "fitted": " (fitted model)"}
"""Each source's entity name → the suffix of its legend labels."""


def log_root(k: int) -> str:
    """The entity root of the ``k``-th log."""
    return f"{ROOT}/log{k}"


def write_recording(runs: list[RunData], result: FitResult, path: str | Path) -> Path:
    """Write the ``.rrd`` of the module docstring for ``runs`` (with their fitted rail velocities) to ``path``."""
    import rerun.blueprint as rrb

    stream = rerun_log.open_stream(save=path)
    groups = list(dict.fromkeys(rerun_log.SERIES[name][0] for name in SIGNALS))
    tabs = []
    for k, data in enumerate(runs):
        sources = {"logged": data.run.signals, "default": predict(data, None),
                   "fitted": predict(data, result.plant_params())}
        for source, values in sources.items():
            columns = {"t": data.run.tick_time, "tick": np.arange(data.run.ticks),
                       **{name: values[:, j] for j, name in enumerate(SIGNALS)}}
            rerun_log.log_series(stream, f"{log_root(k)}/{source}", columns, legend=SOURCES[source])
        views = [rrb.TimeSeriesView(origin=log_root(k), name=rerun_log.GROUPS[group],
                                    contents=[f"$origin/{source}/plots/{group}/**" for source in SOURCES])
                 for group in groups]
        tabs.append(rrb.Grid(*views, grid_columns=2, name=Path(data.run.path).parent.name or log_root(k)))
    stream.send_blueprint(rrb.Blueprint(tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs),
                                        rrb.TimePanel(timeline=rerun_log.TIME_TIMELINE, state="collapsed")))
    rerun_log.finish(stream, [])
    stream.disconnect()
    return Path(path)
