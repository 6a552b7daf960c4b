"""``POST /api/v1/advice``: what would be safe for a stored trajectory (``tipover advise``)."""

from __future__ import annotations

from typing import Any

import anyio

from tipover.app.advice import service
from tipover.app.advice.schemas import AdviceIn
from tipover.app.deps import DB, Adviser
from tipover.app.gate import api_router

router = api_router(prefix="/advice", tags=["advice"])


@router.post("")
async def create_advice(body: AdviceIn, db: DB, _: Adviser) -> dict[str, Any]:
    """Fastest safe time scale and heaviest safe payload of a stored trajectory, with the
    other criteria and the uncertainty band: the JSON of ``tipover advise`` (docs/advisor.md),
    plus the revisions it used.  CPU-bound but short: computed in a worker thread."""
    inputs = await anyio.to_thread.run_sync(
        service.resolve, db, body.trajectory_id, body.system_id, body.parameter_set_id
    )
    return await anyio.to_thread.run_sync(service.compute, inputs, body)
