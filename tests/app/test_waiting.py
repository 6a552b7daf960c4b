"""``?wait``: every waiting request is answered when its analysis finishes, with one
database query per tick for all of them (not one per waiting request)."""

from __future__ import annotations

import asyncio

from sqlalchemy import event, update

from tipover.app.analyses.waiting import TICK_S, Waiters
from tipover.app.models import Analysis


def test_many_waiters_share_one_query_per_tick(demo):
    db = demo.db
    queries: list[str] = []

    def count(conn, cursor, statement, *args):  # type: ignore[no-untyped-def]
        if "FROM analyses" in statement and " IN " in statement:
            queries.append(statement)

    event.listen(db.engine, "before_cursor_execute", count)

    async def scenario() -> tuple[list[bool], list[bool]]:
        w = Waiters(db)
        ids = [1, 2, 3, 4]
        waits = [asyncio.create_task(w.wait(ids[k % 4], 5.0)) for k in range(40)]  # 10 per analysis
        await asyncio.sleep(10 * TICK_S)
        with db.session() as s:  # analyses 1 and 2 finish
            s.execute(update(Analysis).where(Analysis.id.in_([1, 2])).values(status="done"))
        first = await asyncio.gather(*[t for k, t in enumerate(waits) if k % 4 in (0, 1)])
        late = await asyncio.gather(*[w.wait(3, 3 * TICK_S) for _ in range(5)])  # 3 never finishes
        for t in waits:
            t.cancel()
        return first, late

    first, late = asyncio.run(scenario())
    event.remove(db.engine, "before_cursor_execute", count)
    assert first == [True] * 20  # everyone waiting for 1 or 2 was answered
    assert late == [False] * 5  # a wait times out when its analysis does not finish
    ticks = 10 + 3 + 5  # the ticks that passed, with margin
    assert 0 < len(queries) <= ticks, len(queries)  # 40 waiters, yet one query per tick
