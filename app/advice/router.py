"""``POST /api/v1/advice``: what would be safe for a stored trajectory (``tipover advise``)."""

from __future__ import annotations

from typing import Any

import anyio

from tipover.app.advice import service
from tipover.app.advice.schemas import AdviceIn
from tipover.app.gate import api_router
from tipover.app.security import Adviser, DbDep

router = api_router(prefix="/advice", tags=["advice"])


def compute(inputs: service.Inputs, body: AdviceIn) -> dict[str, Any]:
    """The engine's advice on the stored revisions, loaded as the analysis worker loads them."""
    from tipover.app.storage import trajectory_from_npz
    from tipover.core.advisor.advice import advise
    from tipover.core.advisor.margins import Margin
    from tipover.core.model.system import load_system
    from tipover.core.parameters.parameter_set import parameters_from_dict

    system = load_system(inputs.system_document)
    params = parameters_from_dict(
        inputs.parameter_document, system, source=f"parameter set revision {inputs.parameter_set_revision_id}"
    )
    traj = trajectory_from_npz(inputs.arrays, system.joint_names, inputs.trajectory_name)
    out, _ = advise(
        system, params, traj, Margin(body.margin.kind, body.margin.value), "first", body.payload_com
    )
    return out | {
        "trajectory_id": inputs.trajectory_id,
        "system_revision_id": inputs.system_revision_id,
        "parameter_set_revision_id": inputs.parameter_set_revision_id,
    }


@router.post("")
async def create_advice(body: AdviceIn, db: DbDep, _: Adviser) -> dict[str, Any]:
    """Fastest safe time scale and heaviest safe payload of a stored trajectory, with the
    other criteria and the uncertainty band: the JSON of ``tipover advise`` (docs/advisor.md),
    plus the revisions it used.  CPU-bound but short: computed in a worker thread."""

    def load() -> service.Inputs:
        inputs = service.resolve(db, body.trajectory_id, body.system_id, body.parameter_set_id)
        db.rollback()  # no connection held while the engine runs
        return inputs

    inputs = await anyio.to_thread.run_sync(load)
    return await anyio.to_thread.run_sync(compute, inputs, body)
