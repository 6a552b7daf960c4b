"""Serve the dashboard (``static/``), the front-end libraries installed from npm into
``static/node_modules`` at set-up, and viser's own bundled client from the installed package.

The dashboard is one HTML shell whose script routes by path; every page path below answers
that shell, so a bookmarked or reloaded URL works.  Nothing here is fetched from a CDN.
"""

from __future__ import annotations

import re
from pathlib import Path

from fastapi import APIRouter, FastAPI, Request, Response
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.datastructures import QueryParams

from tipover.app.errors import BadRequest
from tipover.app.security import Reader
from tipover.app.web import viser_client

REPO_STATIC = Path(__file__).resolve().parents[2] / "static"  # a checkout (editable install)
PAGES = (
    "/",
    "/login",
    "/analyses",
    "/analyses/{analysis_id}",
    "/analyses/{analysis_id}/report",
    "/compare",
    "/trajectories",
    "/trajectories/{trajectory_id}",
    "/systems",
    "/systems/{system_id}",
    "/parameter-sets",
    "/parameter-sets/{parameter_set_id}",
    "/identification",
    "/identification/{identification_id}",
    "/reviews",
)


def static_dir(configured: Path | None) -> Path:
    """``TIPOVER_STATIC_DIR``, else the checkout's ``static/``."""
    return configured if configured is not None else REPO_STATIC


def vendor(static: Path) -> dict[str, Path]:
    """The npm libraries the dashboard loads, by URL name: where ``npm ci`` put them."""
    return {
        "uplot": static / "node_modules" / "uplot" / "dist",
        "swagger-ui": static / "node_modules" / "swagger-ui-dist",  # the API's docs page
    }


def missing_assets(static: Path) -> list[str]:
    """Front-end files that set-up should have installed but are absent (empty when fine)."""
    libs = vendor(static)
    need = [
        static / "index.html",
        libs["uplot"] / "uPlot.iife.min.js",
        libs["swagger-ui"] / "swagger-ui-bundle.js",
    ]
    return [str(p) for p in need if not p.is_file()]


# what /viser/ plays: a stored recording of ours, nothing else (no ?websocket=, no other URL)
PLAYBACK_PATH = re.compile(r"/api/v1/analyses/[1-9][0-9]{0,17}/scene\.viser")
VISER_PARAMS = {"playbackPath", "darkMode"}


def check_viser_query(query: QueryParams) -> str:
    """The ``playbackPath`` of a ``/viser/`` request, or a 400 saying what is not allowed."""
    unknown = sorted(set(query) - VISER_PARAMS)
    if unknown:
        raise BadRequest(
            f"/viser/ plays stored recordings only; parameter(s) {', '.join(unknown)} are not accepted "
            "(a 'websocket' would connect the page to another server)",
            errors=[{"field": f"query.{k}", "message": "not accepted"} for k in unknown],
        )
    path = query.get("playbackPath", "")
    if len(query.getlist("playbackPath")) != 1 or not PLAYBACK_PATH.fullmatch(path):
        raise BadRequest(
            "give playbackPath=/api/v1/analyses/{id}/scene.viser (the analysis's stored recording)",
            errors=[{"field": "query.playbackPath", "message": "must be /api/v1/analyses/{id}/scene.viser"}],
        )
    return path


def mount_dashboard(app: FastAPI, static: Path) -> None:
    pages = APIRouter(include_in_schema=False)

    def shell() -> FileResponse:
        return FileResponse(static / "index.html", headers={"Cache-Control": "no-cache"})

    for path in PAGES:
        pages.add_api_route(path, shell, methods=["GET"])
    app.state.dashboard_shell = static / "index.html"  # also the 404 page of unknown addresses

    @pages.get("/api/v1/docs")
    def api_docs() -> FileResponse:
        """The API's interactive documentation (Swagger UI, from npm; public like the spec)."""
        return FileResponse(static / "api-docs.html", headers={"Cache-Control": "no-cache"})

    @pages.get("/viser/")
    def viser_page(request: Request, _: Reader) -> HTMLResponse:
        """viser's bundled client playing one stored recording (``?playbackPath=``), behind the
        login, under its own Content-Security-Policy (app/web/viser_client.py)."""
        check_viser_query(request.query_params)
        page, _loader = viser_client.client()
        headers = {"Cache-Control": "private, max-age=3600", "Content-Security-Policy": viser_client.POLICY}
        return HTMLResponse(page, headers=headers)

    @pages.get(viser_client.LOADER_PATH)
    def viser_loader(_: Reader) -> Response:
        """The viser client's loader, moved out of its page so no inline script is needed."""
        _page, loader = viser_client.client()
        cache = {"Cache-Control": "private, max-age=3600"}
        return Response(loader, media_type="text/javascript", headers=cache)

    app.include_router(pages)
    for name, path in vendor(static).items():
        files = StaticFiles(directory=path, check_dir=False)
        app.mount(f"/static/vendor/{name}", files, name=f"vendor-{name}")
    app.mount("/static", StaticFiles(directory=static, check_dir=False), name="static")
