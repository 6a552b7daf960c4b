"""Systems imported from a URDF: the revision, the package blob and the default parameter set.

A system document written by ``tipover system from-urdf`` (or imported from a package here)
carries its URDF's inertials (``parameters``); the system gets them as a parameter set of its
own, so an analysis needs nothing else (``parameter_set_id`` defaults to the newest set).
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from tipover.app import blobs
from tipover.app.models import System, SystemRevision
from tipover.app.parameter_sets import service as parameter_sets
from tipover.app.systems import service
from tipover.app.systems.package import import_package
from tipover.app.systems.package_form import PackageForm
from tipover.app.systems.schemas import SystemIn
from tipover.core.model.system import load_system


def _from_package(db: Session, form: PackageForm) -> tuple[SystemIn, str]:
    """The revision body of a package upload and the package's blob key (bytes staged)."""
    doc = import_package(form.data, form.options)  # 422 naming the member or URDF element
    load_system(doc)  # what the importer wrote must load: a 422 now, never a 500 later
    body = SystemIn(
        document=doc,
        warn_alpha_hat=form.warn_alpha_hat,
        warn_margin_mm=form.warn_margin_mm,
        comment=form.comment,
    )
    return body, blobs.put(db, blobs.stage(db, form.data))


def with_default_parameters(db: Session, row: System, rev: SystemRevision, user_id: int | None) -> None:
    """Add the document's own parameters (a URDF's inertials) as a parameter set of the system."""
    doc = rev.document.get("parameters")
    if isinstance(doc, dict):
        name = f"{row.name} URDF inertials (system revision {rev.revision})"
        parameter_sets.create(db, row.id, name, doc, "from the system document", user_id)


def create(db: Session, body: SystemIn, user_id: int | None, package_key: str | None = None) -> System:
    row = service.create(db, body, user_id, package_key)
    with_default_parameters(db, row, service.latest_revision(db, row.id), user_id)
    return row


def revise(
    db: Session, row: System, body: SystemIn, user_id: int | None, package_key: str | None = None
) -> None:
    with_default_parameters(db, row, service.add_revision(db, row, body, user_id, package_key), user_id)


def create_from_package(db: Session, form: PackageForm, user_id: int | None) -> System:
    """A new system from a robot description package; the package stored once as a blob."""
    body, key = _from_package(db, form)
    return create(db, body, user_id, key)


def revise_from_package(db: Session, row: System, form: PackageForm, user_id: int | None) -> None:
    body, key = _from_package(db, form)
    revise(db, row, body, user_id, key)
