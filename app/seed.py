"""First start: the demo system, its reference parameters, the thesis §5.4 trajectories and
their analyses, and an admin with a one-time login link."""

from __future__ import annotations

import json
from importlib import resources

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from tipover.app.analyses import service as analyses
from tipover.app.models import System, User
from tipover.app.parameter_sets import service as parameter_sets
from tipover.app.security import create_login_link
from tipover.app.systems import service as systems
from tipover.app.systems.schemas import SystemIn
from tipover.app.trajectories import service as trajectories
from tipover.core.presets.make_examples import quintic

DEMO_T = (0.1, 0.2, 0.5, 1.0)


def _csv(T: float) -> bytes:
    t, q, qd, qdd = quintic(T, 1000.0)
    header = ["t"] + [f"{p}{j + 1}" for p in ("q", "qd", "qdd") for j in range(6)]
    rows = [
        ",".join(f"{v:.12g}" for v in (tk, *qk, *qdk, *qddk))
        for tk, qk, qdk, qddk in zip(t, q, qd, qdd, strict=True)
    ]
    return ("\n".join([",".join(header), *rows]) + "\n").encode()


def seed_demo(db: Session, max_samples: int) -> list[int]:
    """Load the demo data into an empty database; returns the queued analysis ids ([] if the
    database already had systems)."""
    if db.scalar(select(func.count(System.id))):
        return []
    presets = resources.files("tipover.core.presets")
    system_doc = json.loads(presets.joinpath("roberta_p80_on_lynx.json").read_text())
    params_doc = json.loads(presets.joinpath("roberta_reference_params.json").read_text())
    system = systems.create(
        db,
        SystemIn(
            document=system_doc, warn_margin_mm=20.0, comment="built-in demo: thesis Tables 2.1, 5.1, 5.2"
        ),
        None,
    )
    ps = parameter_sets.create(
        db, system.id, None, params_doc, "approximate reference, not manufacturer data", None
    )
    ids = []
    for T in DEMO_T:
        traj, _ = trajectories.upload(
            db,
            data=_csv(T),
            name=f"q1_quintic_T{T:g}s.csv",
            content_type="text/csv",
            system_id=system.id,
            user_id=None,
            idempotency_key=None,
            max_samples=max_samples,
        )
        ids.append(analyses.submit(db, None, traj.id, system.id, ps.id, {"nominal": "first"}).id)
    return ids


def ensure_admin(db: Session) -> str | None:
    """Create the first admin when there is no user; returns a login-link token for it."""
    if db.scalar(select(func.count(User.id))):
        return None
    admin = User(username="admin", role="admin")
    db.add(admin)
    db.flush()
    return create_login_link(db, admin, minutes=24 * 60)
