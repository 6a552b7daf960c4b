"""What pyproject.toml cannot say: one import name for the design card's folders, and the
dashboard's npm libraries installed at build time.

The top-level folders keep their names (``app/``, ``core/``, ``static/``, ``alembic/``) and are
mapped under the one package ``tipover`` (``tipover.app``, ``tipover.core``, …) with
``package_dir``, so an install adds no generic top-level import name to site-packages.
``tipover`` itself is a namespace (PEP 420) with no folder of its own.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
FOLDERS = {
    "tipover.app": "app",
    "tipover.core": "core",
    "tipover.static": "static",
    "tipover.alembic": "alembic",
}
# the npm libraries the dashboard serves (app/web/routes.py `vendor_dirs`); nothing else of node_modules
NPM_FILES = ["node_modules/uplot/dist/*", "node_modules/uplot/LICENSE"] + [
    f"node_modules/swagger-ui-dist/{name}"
    for name in (
        "swagger-ui-bundle.js",
        "swagger-ui.css",
        "favicon-32x32.png",
        "favicon-16x16.png",
        "LICENSE",
    )
]


def packages() -> list[str]:
    out = []
    for name in ("tipover.app", "tipover.core"):
        out += [name, *(f"{name}.{p}" for p in find_packages(FOLDERS[name]))]
    return [*out, "tipover.alembic", "tipover.alembic.versions", "tipover.static"]


def install_npm_libraries() -> None:
    """``npm ci`` in static/ unless the locked libraries are already there (a checkout set up
    by ``make``); a build without Node.js and without them fails here, saying so."""
    stamp = ROOT / "static" / "node_modules" / ".installed"
    if stamp.exists() and stamp.stat().st_mtime >= (ROOT / "static" / "package-lock.json").stat().st_mtime:
        return
    npm = shutil.which("npm")
    if npm is None:
        raise SystemExit(
            "building tipover-review needs npm (Node.js 20) to install the dashboard's libraries"
        )
    subprocess.run(
        [npm, "ci", "--prefix", str(ROOT / "static"), "--no-audit", "--no-fund", "--loglevel=error"],
        check=True,
    )
    stamp.touch()


class BuildPy(build_py):
    def run(self) -> None:
        if not self.editable_mode:
            install_npm_libraries()
        super().run()


setup(
    package_dir=FOLDERS,
    packages=packages(),
    package_data={
        "tipover.core.presets": ["*.json", "examples/*"],
        "tipover.alembic": ["script.py.mako"],
        "tipover.static": ["*.html", "css/*.css", "js/*.js", "js/package.json", "js/pages/*.js", *NPM_FILES],
    },
    cmdclass={"build_py": BuildPy},
)
