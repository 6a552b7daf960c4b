"""``GET /api/v1/analyses/{id}/retimed.csv``: the motion retimed to the advisor's safe speed.

A flagged analysis stores the advisor's answer in ``summary["advice"]``
(:func:`app.analyses.compute.advice`); its ``retimed.time_scale`` s plays the same path s times
slower (SPEC §2 time scaling: t' = t0 + s (t - t0), qd' = qd/s, qdd' = qdd/s^2; a platform
path and the trajectory's own payload schedule retimed alike, :func:`core.advisor.speed.retime`).
The file is :func:`core.motion.writers.write_trajectory`'s CSV, which uploads back as a trajectory.
Payloads given in the analysis's ``options`` are not in the file: give them again, with their
times multiplied by s about t0.
"""

from __future__ import annotations

import tempfile
from pathlib import Path, PurePath

import anyio
from fastapi import Response

from tipover.app import blobs
from tipover.app.analyses import service
from tipover.app.analyses.compute import system_of
from tipover.app.common import Id
from tipover.app.disposition import content_disposition
from tipover.app.errors import Conflict
from tipover.app.gate import api_router
from tipover.app.models import SystemRevision, Trajectory
from tipover.app.security import DbDep, Reader
from tipover.app.storage import trajectory_from_npz

router = api_router(prefix="/analyses", tags=["analyses"])


def retimed_csv(arrays: bytes, sysrev: SystemRevision, name: str, scale: float) -> bytes:
    """The stored trajectory (npz ``arrays``) played ``scale`` times slower, as CSV bytes
    (``t, q1..qn, qd1..qdn, qdd1..qddn`` in s, rad, rad/s, rad/s^2, plus platform and payload
    columns)."""
    from tipover.core.advisor.speed import retime
    from tipover.core.motion.writers import write_trajectory

    system = system_of(sysrev)
    traj = trajectory_from_npz(arrays, system.joint_names, name)
    with tempfile.TemporaryDirectory(prefix="tipover-retimed-") as tmp:
        path = Path(tmp) / "retimed.csv"
        write_trajectory(path, retime(traj, scale))
        return path.read_bytes()


@router.get(
    "/{analysis_id}/retimed.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}, "description": "the retimed trajectory"}},
)
async def get_retimed(analysis_id: Id, db: DbDep, _: Reader) -> Response:
    """The analysed trajectory retimed by the advisor's slowest safe time scale
    (``summary.advice.retimed.time_scale``): 409 when the analysis is not done, not flagged,
    already safe at its own speed, or no speed makes it safe."""

    def load() -> tuple[bytes, SystemRevision, str, float]:
        row = service.get(db, analysis_id)
        if row.status != "done":
            raise Conflict(f"analysis {analysis_id} is {row.status}: no advice yet")
        adv = (row.summary or {}).get("advice")
        if adv is None:
            raise Conflict(f"analysis {analysis_id} is not flagged: it has no advice to retime by")
        retimed = adv.get("retimed")
        if retimed is None:
            why = adv.get("error") or (
                "no speed makes it safe"
                if (adv.get("speed") or {}).get("min_time_scale") is None
                else "it needs no slower timing"
            )
            raise Conflict(f"analysis {analysis_id} has no retimed trajectory: {why}")
        traj = db.get(Trajectory, row.trajectory_id)
        sysrev = db.get(SystemRevision, row.system_revision_id)
        assert traj is not None and sysrev is not None  # rows are never deleted
        arrays, name = blobs.get(db, traj.arrays_key), traj.name
        db.expunge(sysrev)
        db.rollback()  # no connection held while the file is written
        return arrays, sysrev, name, float(retimed["time_scale"])

    arrays, sysrev, name, scale = await anyio.to_thread.run_sync(load)
    body = await anyio.to_thread.run_sync(retimed_csv, arrays, sysrev, name, scale)
    stem = PurePath(name).stem or "trajectory"
    filename = f"{stem}_retimed_x{scale:.4g}.csv"
    return Response(
        body, media_type="text/csv", headers={"Content-Disposition": content_disposition(filename)}
    )
