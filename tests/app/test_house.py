"""The house of app/: a router only adapts HTTP.  It takes the request (typed dependencies of
app/deps.py), calls its feature's service, commits and answers; the service builds the
queries, and app/common.py's ``paginate`` pages them.  So no router imports SQLAlchemy, builds
a query or pages by hand, and no module but app/deps.py defines a dependency."""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "app"
ROUTERS = sorted(APP.glob("*/router.py"))
SESSION_QUERIES = {"execute", "scalar", "scalars", "get", "query"}
"""What a router may not ask its session ``db``: a query (``db.commit``/``rollback`` it may)."""


def _where(path: Path, node: ast.AST) -> str:
    return f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', 0)}"


def _called_name(node: ast.Call) -> str | None:
    if isinstance(node.func, ast.Name):
        return node.func.id
    if isinstance(node.func, ast.Attribute):
        return node.func.attr
    return None


def _receiver(node: ast.Call) -> str | None:
    """``db`` of ``db.scalar(...)``; None for a plain call."""
    if isinstance(node.func, ast.Attribute) and isinstance(node.func.value, ast.Name):
        return node.func.value.id
    return None


def test_the_routers_exist():
    names = {p.parent.name for p in ROUTERS}
    assert {"systems", "parameter_sets", "trajectories", "analyses", "reviews", "users"} <= names
    assert {"identifications", "advice"} <= names


def test_no_router_imports_sqlalchemy():
    bad = []
    for path in ROUTERS:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "sqlalchemy":
                bad.append(f"{_where(path, node)}: from {node.module} import ...")
            elif isinstance(node, ast.Import) and any(a.name.startswith("sqlalchemy") for a in node.names):
                bad.append(f"{_where(path, node)}: import sqlalchemy")
    assert not bad, "routers adapt HTTP; queries belong to the feature's service:\n" + "\n".join(bad)


def test_no_router_builds_a_query_or_pages_by_hand():
    """``select(...)``, ``func.count``, ``.offset(...)``/``.limit(...)`` anywhere, and
    ``db.execute``/``scalar``/``scalars``/``get``/``query`` on the session: a service function
    (and ``paginate``) does that."""
    bad = []
    for path in ROUTERS:
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Call):
                continue
            name, receiver = _called_name(node), _receiver(node)
            if (
                name == "select"
                or (name in ("offset", "limit") and isinstance(node.func, ast.Attribute))
                or (name == "count" and receiver == "func")
                or (name in SESSION_QUERIES and receiver == "db")
            ):
                shown = ast.unparse(node.func) if receiver is not None or name == "select" else f"….{name}"
                bad.append(f"{_where(path, node)}: {shown}(...)")
    assert not bad, "routers adapt HTTP; queries belong to the feature's service:\n" + "\n".join(sorted(bad))


def test_no_router_builds_a_page_by_hand():
    """``Page(items=..., total=...)`` is built by app.common.paginate only."""
    bad = []
    for path in ROUTERS:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and _called_name(node) == "Page":
                bad.append(f"{_where(path, node)}: Page(...)")
    assert not bad, bad


def test_dependencies_are_declared_in_app_deps_only():
    """``Depends(...)`` in one module: routers use its typed names (DB, Reader, Paging, …)."""
    bad = []
    for path in sorted(APP.rglob("*.py")):
        if path == APP / "deps.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and _called_name(node) == "Depends":
                bad.append(f"{_where(path, node)}: Depends(...)")
            elif isinstance(node, ast.ImportFrom) and node.module == "fastapi":
                if any(a.name == "Depends" for a in node.names):
                    bad.append(f"{_where(path, node)}: imports Depends")
    assert not bad, "typed dependencies live in app/deps.py:\n" + "\n".join(bad)


def test_every_exception_of_app_is_an_app_error():
    """Every exception class app/ defines derives from app.errors.AppError, so the API answers
    each with its own status as problem+json (the command-line tools' own errors aside: they
    are lines on stderr)."""
    classes = []
    for path in sorted(APP.rglob("*.py")):
        if path.name in ("cli.py", "accounts_cli.py"):
            continue
        classes += [(path, n) for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.ClassDef)]
    app_errors = {"AppError"}
    grew = True
    while grew:  # subclasses of subclasses, in any order
        grew = False
        for _, cls in classes:
            bases = {ast.unparse(b).split(".")[-1] for b in cls.bases}
            if cls.name not in app_errors and bases & app_errors:
                app_errors.add(cls.name)
                grew = True
    builtin_errors = {
        name for name, v in vars(builtins).items() if isinstance(v, type) and issubclass(v, BaseException)
    }
    bad = [
        f"{_where(path, cls)}: {cls.name}({', '.join(ast.unparse(b) for b in cls.bases)})"
        for path, cls in classes
        if cls.name != "AppError"
        and cls.name not in app_errors
        and {ast.unparse(b).split(".")[-1] for b in cls.bases} & (builtin_errors | {"HTTPException"})
    ]
    assert not bad, "every error of app/ is an AppError (app/errors.py):\n" + "\n".join(bad)
