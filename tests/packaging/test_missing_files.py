"""A dashboard file that is not there answers 404, never 500: a missing asset, a missing npm
library folder (no ``npm ci`` yet), a whole missing static folder (a wrong TIPOVER_STATIC_DIR)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from tipover.app.config import Settings
from tipover.app.db import upgrade
from tipover.app.main import create_app
from tipover.app.web.routes import REPO_STATIC, assets_advice, missing_assets

HTML = {"accept": "text/html"}


def client(tmp_path: Path, static: Path) -> TestClient:
    settings = Settings(data_dir=tmp_path / "data", static_dir=static)
    upgrade(settings)
    return TestClient(create_app(settings), raise_server_exceptions=False)


@pytest.mark.parametrize("what", ["no static folder", "no node_modules", "no index.html"])
def test_a_missing_file_or_folder_is_a_404(tmp_path, what):
    static = tmp_path / "static"
    if what != "no static folder":
        shutil.copytree(REPO_STATIC, static, ignore=shutil.ignore_patterns("node_modules", "tests"))
    if what == "no index.html":
        (static / "index.html").unlink()
    with client(tmp_path, static) as c:
        for path in ("/static/js/nope.js", "/static/vendor/uplot/uPlot.iife.min.js", "/static/vendor/x/y.js"):
            assert c.get(path).status_code == 404, path
        shell = 200 if what == "no node_modules" else 404
        expected = {"/analyses": shell, "/analyses/3": shell, "/no-such-page": 404}
        expected["/api/v1/docs"] = 404 if what == "no static folder" else 200
        assert {path: c.get(path, headers=HTML).status_code for path in expected} == expected
        if what != "no node_modules":  # the page's problem says which file is missing
            assert "index.html is missing" in c.get("/analyses", headers=HTML).json()["detail"]
        assert c.get("/api/v1/health").status_code == 200  # the API works without the dashboard


def test_the_start_up_advice_fits_where_the_files_should_be(tmp_path):
    assert missing_assets(tmp_path) and "TIPOVER_STATIC_DIR" in assets_advice(tmp_path)
    assert "npm ci" in assets_advice(REPO_STATIC)  # this checkout
