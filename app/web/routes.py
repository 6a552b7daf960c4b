"""Serve the dashboard (``static/``), the front-end libraries installed from npm into
``static/node_modules`` at set-up, and viser's own bundled client from the installed package.

The dashboard is one HTML shell whose script routes by path; every page path below answers
that shell, so a bookmarked or reloaded URL works.  Nothing here is fetched from a CDN.

``static/`` is the checkout's folder or, installed, the package ``tipover.static`` (the wheel
carries the dashboard's files and the npm files it loads: setup.py).  A file that is not
there, or a whole folder, answers 404, never 500.
"""

from __future__ import annotations

import re
from pathlib import Path

from fastapi import APIRouter, FastAPI, Request, Response
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.datastructures import QueryParams

from tipover.app.deps import Reader
from tipover.app.errors import BadRequest, NotFound
from tipover.app.web import viser_client

# the checkout's static/ (app/web/ -> static/) or, installed, tipover/static (tipover/app/web/ -> ...)
REPO_STATIC = Path(__file__).resolve().parents[2] / "static"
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
    """``TIPOVER_STATIC_DIR``, else the checkout's ``static/`` (the installed package's)."""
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


def assets_advice(static: Path) -> str:
    """How to get the missing front-end files, for the start-up warning: a checkout installs
    them with npm, an installed package's wheel carries them (if not, it was built wrongly),
    and a ``TIPOVER_STATIC_DIR`` must hold a copy of static/ with its node_modules."""
    if static != REPO_STATIC:
        return (
            f"TIPOVER_STATIC_DIR={static} must hold the dashboard (static/ with its node_modules); "
            "unset it to serve the installed package's own"
        )
    if (static.parent / "setup.py").is_file():  # a checkout
        return "run `make serve`, or `npm ci --prefix static`"
    return "reinstall tipover-review from a wheel or `pip install .` (the build installs them with npm)"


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


class Assets(StaticFiles):
    """Starlette's StaticFiles, except that a directory which is not there (no ``npm ci`` yet, a
    wrong ``TIPOVER_STATIC_DIR``) is a 404 for each of its files like any missing file, instead
    of a RuntimeError (a 500) on every request."""

    async def check_config(self) -> None:
        return None


def page_file(path: Path) -> FileResponse:
    """One of the dashboard's HTML files, or a 404 saying which file is missing."""
    if not path.is_file():
        raise NotFound(f"the dashboard is not installed here: {path} is missing (the API works without it)")
    return FileResponse(path, headers={"Cache-Control": "no-cache"})


def mount_dashboard(app: FastAPI, static: Path) -> None:
    pages = APIRouter(include_in_schema=False)
    index = static / "index.html"

    def shell() -> FileResponse:
        return page_file(index)

    for path in PAGES:
        pages.add_api_route(path, shell, methods=["GET"])
    # also the 404 page of unknown addresses (app/errors.py), when there is one
    app.state.dashboard_shell = index if index.is_file() else None

    @pages.get("/api/v1/docs")
    def api_docs() -> FileResponse:
        """The API's interactive documentation (Swagger UI, from npm; public like the spec)."""
        return page_file(static / "api-docs.html")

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
        app.mount(f"/static/vendor/{name}", Assets(directory=path, check_dir=False), name=f"vendor-{name}")
    app.mount("/static", Assets(directory=static, check_dir=False), name="static")
