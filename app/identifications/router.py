"""``/identifications``: run an identification from uploaded force-torque logs (admin), list the
runs, read one with its report, download the self-contained HTML report."""

from __future__ import annotations

import logging
import time
from typing import Annotated

import anyio
from fastapi import Query, Request, Response

from tipover.app.analyses import service as analyses
from tipover.app.common import Id, Page
from tipover.app.deps import DB, Admin, Paging, Reader
from tipover.app.disposition import content_disposition
from tipover.app.gate import api_router, multipart_body
from tipover.app.identifications import service
from tipover.app.identifications.compute import identify_in_worker
from tipover.app.identifications.form import FILE_FIELDS, MODELS, TEXT_FIELDS, parse_form
from tipover.app.identifications.schemas import IdentificationDetail, IdentificationOut

log = logging.getLogger("tipover")
router = api_router(prefix="/identifications", tags=["identifications"])

_TEXT = {name: {"type": "string"} for name in TEXT_FIELDS}
UPLOAD_BODY = multipart_body(
    _TEXT
    | {
        "offset": {"type": "string", "format": "binary", "description": "t,fx,fy,fz,mx,my,mz"},
        "logs": {
            "type": "array",
            "minItems": 1,
            "items": {"type": "string", "format": "binary"},
            "description": "t,q1..qn,fx,fy,fz,mx,my,mz; the first identifies, the others cross-validate",
        },
        "model": {"type": "string", "enum": list(MODELS)},
        "physical": {"type": "string", "enum": ["true", "false"]},
    },
    required=list(FILE_FIELDS),
)
# The report is self-contained (inline CSS and SVG): it may load nothing, run nothing, and be
# framed only by the dashboard.
REPORT_CSP = "default-src 'none'; style-src 'unsafe-inline'; img-src data:; frame-ancestors 'self'"


@router.post("", response_model=IdentificationDetail, status_code=201, openapi_extra=UPLOAD_BODY)
async def create_identification(request: Request, db: DB, who: Admin) -> IdentificationDetail:
    """Identify wrench parameters from an offset recording and one or more logs (multipart, see
    the request body; readings raw in S_s, N and N m) and store the result as a new revision of
    ``parameter_set_id`` (default: the default system's set), with std, covariance and provenance;
    ``reanalyze_trajectory_ids`` are analysed again with it.  Bad files: 422 naming file, line and
    column."""
    body = await request.body()
    form = await anyio.to_thread.run_sync(parse_form, body, request.headers.get("content-type", ""))
    target = await anyio.to_thread.run_sync(service.target, db, form.parameter_set_id)
    t0 = time.perf_counter()
    result = await identify_in_worker(service.job(target, form))
    log.info(
        "identification for parameter set %s: %.2f s in the worker process, %.2f s wall",
        target.parameter_set_id,
        result["compute_s"],
        time.perf_counter() - t0,
    )

    def store() -> IdentificationDetail:
        row = service.store(db, target, form, result, who.user.id)
        return service.detail(db, row)

    out = await anyio.to_thread.run_sync(store)
    analyses.dispatch(request.app.state, out.analysis_ids)
    return out


@router.get("", response_model=Page[IdentificationOut])
def list_identifications(
    db: DB, _: Reader, page: Paging, parameter_set_id: Id | None = None
) -> Page[IdentificationOut]:
    return service.page(db, page, parameter_set_id)


@router.get("/{identification_id}", response_model=IdentificationDetail)
def get_identification(identification_id: Id, db: DB, _: Reader) -> IdentificationDetail:
    return service.detail(db, service.get(db, identification_id))


@router.get(
    "/{identification_id}/report.html",
    response_class=Response,
    responses={200: {"content": {"text/html": {}}, "description": "the self-contained HTML report"}},
)
def get_report(
    identification_id: Id,
    db: DB,
    _: Reader,
    download: Annotated[bool, Query(description="as an attachment (a file to keep)")] = False,
) -> Response:
    row = service.get(db, identification_id)
    headers = {"Content-Security-Policy": REPORT_CSP}
    if download:
        headers["Content-Disposition"] = content_disposition(f"identification-{row.id}.html")
    return Response(row.report_html, media_type="text/html; charset=utf-8", headers=headers)
