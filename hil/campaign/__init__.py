"""Fault campaigns: a TOML spec of faults, drills, studies, grids and seeds, expanded into
runs (:mod:`.spec`), each run one Dask task owning its own process tree (:mod:`.task`),
executed and recorded resumably (:mod:`.execute`), judged against each cell's expectation
(:mod:`.expect`) and collected into one table with its aggregate and plots (:mod:`.table`).
``phoenix-hil campaign`` is the CLI (hil/commands/campaign.py); ``matrix.toml`` here the
built-in fault matrix.
"""
