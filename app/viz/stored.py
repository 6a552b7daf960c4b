"""The scene of a stored analysis: its :class:`SceneInput` from the database records (for the
recording and the live viewer), and its ``.viser`` recording, made once and kept.

A recording is made by an embedded worker when it has no analysis to run (so recordings never
slow analyses down), by a Celery worker right after the analysis, or on the first request
for it.  Whoever is first stores it; the others' identical recording is dropped.
"""

from __future__ import annotations

import logging

import numpy as np
import viser
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from tipover.app import blobs
from tipover.app.analyses.compute import options_payloads, params_of, system_of
from tipover.app.db import Database
from tipover.app.models import (
    Analysis,
    AnalysisResult,
    AnalysisScene,
    ParameterSetRevision,
    SystemRevision,
    Trajectory,
)
from tipover.app.storage import timeline_from_parquet, trajectory_from_npz
from tipover.app.systems.package import unpacked
from tipover.app.viz.recording import record_scene
from tipover.app.viz.robot_meshes import RobotMeshes, load_meshes
from tipover.app.viz.scene import SceneInput

log = logging.getLogger("tipover.scene")


def scene_input(db: Session, analysis: Analysis) -> SceneInput:
    """The SceneInput of a done analysis (exactly the inputs it was run on)."""
    traj = db.get(Trajectory, analysis.trajectory_id)
    sysrev = db.get(SystemRevision, analysis.system_revision_id)
    prev = db.get(ParameterSetRevision, analysis.parameter_set_revision_id)
    res = db.get(AnalysisResult, analysis.id)
    assert traj is not None and sysrev is not None and prev is not None and res is not None
    system = system_of(sysrev)
    trajectory = trajectory_from_npz(blobs.get(db, traj.arrays_key), system.joint_names, traj.name)
    table = timeline_from_parquet(blobs.get(db, res.timeline_key))
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    payloads = (*trajectory.payloads, *options_payloads(dict(analysis.options or {})))
    return SceneInput(
        meshes=package_meshes(db, sysrev),
        system=system,
        t=np.asarray(columns["t"]),
        q=trajectory.q,
        columns=columns,
        params=params_of(prev, system),
        payloads=[(p.mass, p.com_e, p.t_grasp, p.t_release) for p in payloads],
        warn_alpha_hat=sysrev.warn_alpha_hat,
        warn_margin_mm=sysrev.warn_margin_mm,
    )


def package_meshes(db: Session, sysrev: SystemRevision) -> RobotMeshes | None:
    """The robot's own meshes when the revision came from a robot description package."""
    if sysrev.package_key is None:
        return None
    source = dict(sysrev.document.get("source") or {})
    root = unpacked(sysrev.package_key, blobs.get(db, sysrev.package_key))
    dirs = [root / d for d in source.get("package_dirs", ["."])]
    tree = sysrev.document["arm"]["tree"]
    return load_meshes(root / source["urdf"], root, dirs, str(tree.get("base_link", "base_link")))


def record(db: Database, analysis_id: int) -> bytes | None:
    """The stored recording of a done analysis, made now if there is none; None if the
    analysis is not done."""
    with db.session() as s:
        existing = s.get(AnalysisScene, analysis_id)
        if existing is not None:
            return existing.recording
        a = s.get(Analysis, analysis_id)
        if a is None or a.status != "done":
            return None
        inp = scene_input(s, a)
    blob = record_scene(inp)
    try:
        with db.session() as s:
            s.add(AnalysisScene(analysis_id=analysis_id, recording=blob, viser_version=viser.__version__))
    except IntegrityError:  # another process stored the same scene first
        log.info("analysis %s: scene already recorded elsewhere", analysis_id)
    return blob


def next_without_scene(db: Database, exclude: set[int] | frozenset[int] = frozenset()) -> int | None:
    """The newest done analysis without a recorded scene (people look at recent ones), not
    among ``exclude``."""
    with db.session() as s:
        return s.scalar(
            select(Analysis.id)
            .where(
                Analysis.id.not_in(sorted(exclude)),
                Analysis.status == "done",
                ~select(AnalysisScene.analysis_id).where(AnalysisScene.analysis_id == Analysis.id).exists(),
            )
            .order_by(Analysis.id.desc())
            .limit(1)
        )


def finished_analyses(db: Database, limit: int = 200) -> list[tuple[int, str]]:
    """(id, "trajectory name (verdict)") of the newest finished analyses, for the live viewer's list."""
    with db.session() as s:
        rows = s.execute(
            select(Analysis.id, Trajectory.name, Analysis.verdict)
            .join(Trajectory, Trajectory.id == Analysis.trajectory_id)
            .where(Analysis.status == "done")
            .order_by(Analysis.id.desc())
            .limit(limit)
        )
        return [(aid, f"{name} ({verdict})") for aid, name, verdict in rows]


def finished_scene_input(db: Database, analysis_id: int) -> SceneInput:
    """The scene input of a finished analysis (the live viewer plays only those)."""
    with db.session() as s:
        a = s.get(Analysis, analysis_id)
        if a is None or a.status != "done":
            raise LookupError(f"analysis {analysis_id} is not a finished analysis")
        return scene_input(s, a)
