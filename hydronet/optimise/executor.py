"""Evaluations on dask.distributed with an on-disk store, so a killed study resumes.

    with Executor(store="out/evaluations", workers=2) as ex:
        summary = ex.run(specs)          # specs: dicts with a unique "key"

Each spec is run by ``function(spec)`` (default :func:`hydronet.optimise.problem.simulate`)
on a dask worker: a ``LocalCluster`` of ``workers`` single-threaded processes on this
machine (default: its cores), or the cluster at ``scheduler`` (an address such as
``tcp://10.0.0.5:8786``). Every finished evaluation is written at once to
``store/<key>.json`` (atomically: temporary file, then rename) as

    {"key", "status": "ok" | "failed", "attempts", "error", "spec", "result"}

and specs whose file exists are not run again. An evaluation that raises is resubmitted up
to ``retries`` times; if it still fails it is stored as ``failed`` with the error, never
dropped. ``stop_after`` stops after that many new evaluations (as a kill would), raising
:class:`StudyInterruptedError`.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

from hydronet.errors import HydronetError
from hydronet.optimise import problem
from hydronet.output_folders import writing


class StudyInterruptedError(HydronetError):
    """The executor stopped after its ``stop_after`` budget of new evaluations."""


@dataclass
class RunSummary:
    """Records by key (in the order of the specs), and what this run did."""

    records: dict[str, dict] = field(default_factory=dict)
    computed: list[str] = field(default_factory=list)  # keys run now
    reused: list[str] = field(default_factory=list)  # keys found in the store
    failed: list[str] = field(default_factory=list)  # keys stored as failed (now or before)


class Executor:
    """Runs evaluations on dask.distributed, storing each as it completes."""

    def __init__(self, store: str | Path, workers: int | None = None,
                 scheduler: str | None = None, retries: int = 1, progress: bool = False,
                 function: Callable[[dict], dict] | None = None,
                 stop_after: int | None = None):
        self.store = Path(store)
        with writing(self.store):
            self.store.mkdir(parents=True, exist_ok=True)
        self.workers = workers or os.cpu_count() or 1
        self.scheduler = scheduler
        self.retries = int(retries)
        self.progress = progress
        self.function = function
        self.remaining = stop_after  # new evaluations still allowed (None: no limit)
        self._client = None
        self._cluster = None

    # ------------------------------------------------------------- lifecycle
    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def client(self):
        """The dask client (the cluster starts on first use)."""
        if self._client is None:
            # deferred: heavy optional import (dask.distributed)
            from dask.distributed import Client, LocalCluster

            if self.scheduler:
                try:
                    self._client = Client(self.scheduler, timeout="20s")
                except OSError as exc:
                    raise HydronetError(f"cannot reach the dask scheduler at "
                                        f"{self.scheduler}: {exc}") from None
            else:
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None,
                                             silence_logs=50)
                self._client = Client(self._cluster)
        return self._client

    def close(self) -> None:
        """Shut the client and any local cluster down."""
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None

    # ------------------------------------------------------------- store
    def path_of(self, key: str) -> Path:
        """Where the evaluation ``key`` is stored."""
        return self.store / f"{key}.json"

    def load(self, key: str) -> dict | None:
        """The stored record of ``key``, or None."""
        path = self.path_of(key)
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            return None  # a torn file (cannot happen with the atomic write): run it again

    def _save(self, record: dict) -> None:
        """Store ``record`` whole (temporary file, then rename); a fault removes the
        temporary file and raises :class:`~hydronet.errors.OutputError`."""
        path = self.path_of(record["key"])
        with writing(path):
            fd, tmp = tempfile.mkstemp(dir=self.store, prefix=".tmp-", suffix=".json")
            try:
                with os.fdopen(fd, "w") as f:
                    json.dump(record, f)
                os.replace(tmp, path)
            except BaseException:
                with suppress(OSError):
                    os.unlink(tmp)
                raise

    # ------------------------------------------------------------- running
    def run(self, specs: list[dict], desc: str = "evaluations") -> RunSummary:
        """Run every spec not yet in the store; return all their records."""
        # deferred: heavy optional import (dask.distributed, tqdm)
        from dask.distributed import as_completed
        from tqdm import tqdm

        summary = RunSummary()
        todo: dict[str, dict] = {}
        for s in specs:
            record = self.load(s["key"])
            if record is not None:
                summary.records[s["key"]] = record
                summary.reused.append(s["key"])
            elif s["key"] not in todo:
                todo[s["key"]] = s
        if todo:
            if self.remaining is not None and self.remaining <= 0:
                raise StudyInterruptedError("stopped before any new evaluation (stop_after)")
            self._run(todo, summary, as_completed, tqdm, desc)
        summary.records = {s["key"]: summary.records[s["key"]] for s in specs}
        summary.failed = [k for k, r in summary.records.items() if r["status"] != "ok"]
        return summary

    def _run(self, todo: dict, summary: RunSummary, as_completed, tqdm, desc: str) -> None:
        function = self.function or problem.simulate
        client = self.client
        attempts = dict.fromkeys(todo, 0)
        futures = {}
        for key, s in todo.items():
            futures[client.submit(function, s, pure=False)] = key
            attempts[key] = 1
        queue = as_completed(list(futures))
        bar = tqdm(total=len(todo), desc=desc, disable=not self.progress, leave=False)
        try:
            for future in queue:
                key = futures.pop(future)
                if future.status == "finished":
                    record = dict(key=key, status="ok", attempts=attempts[key], error=None,
                                  spec=todo[key], result=future.result())
                elif attempts[key] <= self.retries:
                    retry = client.submit(function, todo[key], pure=False)
                    attempts[key] += 1
                    futures[retry] = key
                    queue.add(retry)
                    continue
                else:
                    exc = future.exception()
                    record = dict(key=key, status="failed", attempts=attempts[key],
                                  error=f"{type(exc).__name__}: {exc}", spec=todo[key],
                                  result=None)
                self._save(record)
                summary.records[key] = record
                summary.computed.append(key)
                bar.update(1)
                if self.remaining is not None:
                    self.remaining -= 1
                    if self.remaining <= 0 and futures:
                        client.cancel(list(futures))
                        raise StudyInterruptedError(f"stopped after {len(summary.computed)} new "
                                               f"evaluations (stop_after)")
        finally:
            bar.close()
