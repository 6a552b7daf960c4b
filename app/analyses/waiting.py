"""``POST /analyses?wait=S``: many editors waiting for their results cost one query per tick.

Each waiting request registers its analysis id and awaits a future; one poller task per app
asks the database every ``TICK_S`` which of the waited-for analyses have finished (a single
``SELECT id ... WHERE id IN (...)``) and resolves their futures.  The worker is another
process (or machine), so the database is the only place the news can come from; polling it
once for everybody, instead of once per waiting request, keeps 100 waiting editors from
costing 2,000 queries a second.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import defaultdict

import anyio
from sqlalchemy import select

from tipover.app.db import Database
from tipover.app.models import Analysis

TICK_S = 0.05
FINISHED = ("done", "failed")


class Waiters:
    """Futures of waiting requests by analysis id, and the poller that resolves them."""

    def __init__(self, db: Database) -> None:
        self.db = db
        self.waiting: dict[int, list[asyncio.Future[None]]] = defaultdict(list)
        self.task: asyncio.Task[None] | None = None

    async def wait(self, analysis_id: int, timeout_s: float) -> bool:
        """True when the analysis finished within ``timeout_s``."""
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self.waiting[analysis_id].append(fut)
        if self.task is None or self.task.done():
            self.task = asyncio.create_task(self._poll())
        try:
            await asyncio.wait_for(asyncio.shield(fut), timeout_s)
            return True
        except TimeoutError:
            return False
        finally:
            futs = self.waiting.get(analysis_id, [])
            with contextlib.suppress(ValueError):
                futs.remove(fut)
            if not futs:
                self.waiting.pop(analysis_id, None)

    def _finished(self, ids: list[int]) -> list[int]:
        with self.db.session() as s:
            return list(
                s.scalars(select(Analysis.id).where(Analysis.id.in_(ids), Analysis.status.in_(FINISHED)))
            )

    async def _poll(self) -> None:
        while self.waiting:
            await asyncio.sleep(TICK_S)
            ids = sorted(self.waiting)
            if not ids:
                break
            try:
                done = await anyio.to_thread.run_sync(self._finished, ids)
            except Exception:  # the database away for a moment: the next tick tries again
                continue
            for aid in done:
                for fut in self.waiting.get(aid, []):
                    if not fut.done():
                        fut.set_result(None)
