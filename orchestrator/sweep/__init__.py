"""Monte-Carlo safety sweeps on Dask: ``lvca sweep``.

A sweep runs many random episodes, each once per avoidance method, and appends
one JSON record per (episode, method) to a results file as soon as it finishes.

- The **config** (:mod:`.config`, :class:`SweepConfig`, :func:`load_config`) says what
  runs: a random square arena of Unicycles (the default), or the user's scenario
  (``scenario``) with what ``[randomize]`` declares (:mod:`.randomize`) drawn per
  episode; :mod:`.fleet` reads that scenario's robots and where their starts live, and
  :mod:`.arena` an arena's plant (its ``fmu``, ``ports`` and ``start_parameters``). Its
  errors are :class:`SweepConfigError` (:mod:`.errors`, at the bottom: config -> fleet ->
  errors run one way).
- An **episode** (:mod:`.episodes`, :class:`Episode`, :func:`make_episode`) draws from
  its own stream ``SeedSequence(seed, spawn_key=(i,))``, so it does not depend on how
  many episodes the sweep has nor on the order in which they run.
- A **task** (:mod:`.tasks`, :func:`run_task`) is one episode with one method, loaded,
  simulated and summarised into a compact record. The same :class:`Episode` is sent
  for every method, so the methods are compared on identical episodes. The run goes on
  in a forked process watched for a hung FMU (:mod:`.watch`): a hang or a crash ends
  only that run, recorded with ``status`` ``"hung"`` or ``"error"``.
- The **results file** (:mod:`.results`) starts with a header holding the config;
  every other line is a record, fsync'd as it arrives; rerunning resumes. Each record
  says how much the method changed the command twice: ``filter_transparency`` (the
  filter's own, against the command it received) and ``transparency`` (applied against
  commanded, with the delays' part).
- The tasks **run** on Dask (:mod:`.cluster`, :func:`run_sweep`), with a progress line
  (:mod:`.progress`); the **aggregate** (:mod:`.table`) goes to the terminal and to
  ``results.md`` and ``results.csv`` beside the results file.

``python -m orchestrator.sweep ...`` is ``lvca sweep ...``; the options are in
:mod:`orchestrator.cli.sweep`.
"""
from .cluster import SchedulerError, SweepOutcome, connect, run_sweep
from .config import (DEFAULT_OPERATOR_RANGES, EXTENSIBLE_KEYS, SweepConfig, SweepConfigError, load_config)
from .episodes import Episode, episode_rng, make_episode
from .fleet import KNOWN_START_PARAMETERS, Fleet, FleetRobot, load_fleet
from .progress import SweepProgress
from .randomize import RANDOMIZE_KEYS
from .results import (DEFAULT_RESULTS, RECORD_KEYS, RESULTS_FORMAT, ResultsFile, ResultsLocked, ResultsMismatch,
                      config_differences, header, read_results, record_problem)
from .table import (TABLE_COLUMNS, Z95, aggregate, format_csv, format_table, table_paths, wilson_interval,
                    write_tables)
from .tasks import episode_scenario, fleet_toml, run_task, scenario_toml

__all__ = [
    "DEFAULT_OPERATOR_RANGES", "DEFAULT_RESULTS", "EXTENSIBLE_KEYS", "KNOWN_START_PARAMETERS", "RANDOMIZE_KEYS",
    "RECORD_KEYS", "RESULTS_FORMAT", "TABLE_COLUMNS", "Z95", "Episode", "Fleet", "FleetRobot", "ResultsFile",
    "ResultsLocked", "ResultsMismatch", "SchedulerError", "SweepConfig", "SweepConfigError", "SweepOutcome",
    "SweepProgress", "aggregate", "config_differences", "connect", "episode_rng", "episode_scenario",
    "fleet_toml", "format_csv", "format_table", "header", "load_config", "load_fleet", "make_episode",
    "read_results", "record_problem", "run_sweep", "run_task", "scenario_toml", "table_paths",
    "wilson_interval", "write_tables",
]
