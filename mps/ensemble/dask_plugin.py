"""The Dask worker plugin of the ensembles (imports distributed: loaded only by
`mps.ensemble.dask_run` when a run goes to a Dask cluster)."""
from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from mps.ensemble.member import worker_init


class WarmPlugin(WorkerPlugin):
    """`mps.ensemble.member.worker_init` once per worker process, when it joins (also a
    worker that replaces a dead one); ``quiet_signals``: the worker process ignores SIGINT
    and SIGTERM (the parent stops the members: `mps.ensemble.interrupt`)."""
    name = "mps-ensemble-warm"

    def __init__(self, backend="numba", quiet_signals=False):
        self.backend = backend
        self.quiet_signals = quiet_signals

    def setup(self, worker):
        worker_init(None, self.backend, quiet_signals=self.quiet_signals)
