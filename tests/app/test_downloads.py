"""Downloads and the files on disk, on SQLite and PostgreSQL (security issue 12, items 5, 12).

- Every stored name downloads: ``Content-Disposition`` per RFC 6266 (a Latin-1-safe header,
  the exact name in the RFC 5987 ``filename*``), also for names stored before uploads refused
  control characters (written into the database directly here).
- Uploads refuse names with control characters (Unicode category C) with a 422 naming the
  field: the ``name`` query parameter, the multipart ``name`` field, the file part's filename,
  the identification's ``offset`` / ``logs`` files.
- The data directory, the SQLite file (and its -wal/-shm) and the blob files are private to the
  service's user (0700 / 0600), whatever the umask.
"""

from __future__ import annotations

import os
import re
import stat
import unicodedata
from collections.abc import Iterator
from contextlib import contextmanager
from urllib.parse import unquote

import pytest
from sqlalchemy import func, select, update

from tipover.app.config import Settings
from tipover.app.db import Database, upgrade
from tipover.app.disposition import content_disposition
from tipover.app.models import Trajectory

from .conftest import Service
from .test_api import API, csv_bytes
from .test_identification_api import synthetic_files

BOUNDARY = "tipover-test-boundary"


def multipart(*parts: tuple[str, bytes | str | None, bytes]) -> tuple[bytes, dict[str, str]]:
    """A multipart/form-data body built by hand (HTTP clients escape or refuse the characters
    under test): (field name, filename or None for a text field, data) per part."""
    body = b""
    for field, filename, data in parts:
        disp = f'Content-Disposition: form-data; name="{field}"'.encode()
        if filename is not None:
            raw = filename.encode() if isinstance(filename, str) else filename
            disp += b'; filename="' + raw + b'"\r\nContent-Type: text/csv'
        body += f"--{BOUNDARY}\r\n".encode() + disp + b"\r\n\r\n" + data + b"\r\n"
    body += f"--{BOUNDARY}--\r\n".encode()
    return body, {"content-type": f"multipart/form-data; boundary={BOUNDARY}"}


def filename_star(header: str) -> str:
    """The name an RFC 6266 client saves to: ``filename*`` (UTF-8, percent-encoded), else
    ``filename``."""
    star = re.search(r"; filename\*=([^;\s]*)", header)
    if star:
        charset, _, encoded = star.group(1).partition("''")
        assert charset == "UTF-8", header
        return unquote(encoded, encoding="utf-8", errors="strict")
    plain = re.search(r'; filename="([^"]*)"', header)
    assert plain, header
    return plain.group(1)


def saved_as(name: str) -> str:
    """What the helper promises to keep of a stored name: all but control characters and path
    separators (``/``, ``\\`` become ``_``) and surrounding blanks; ``download`` for nothing."""
    kept = "".join(ch for ch in name if unicodedata.category(ch)[0] != "C")
    return kept.replace("/", "_").replace("\\", "_").strip() or "download"


def assert_safe_header(header: str) -> None:
    """What a server can send and every client parses: Latin-1 (in fact ASCII), no CR/LF/NUL,
    balanced quotes, the ASCII fallback ``filename`` present."""
    header.encode("ascii")
    assert not any(c in header for c in "\r\n\x00"), repr(header)
    assert header.startswith('attachment; filename="') and header.count('"') == 2, header


def count(svc: Service) -> int:
    return svc.client.get(f"{API}/trajectories", headers=svc.as_("viewer")).json()["total"]


NAMES = [
    "Messung Größe.csv",  # Latin-1
    "軌跡 テスト.csv",  # outside Latin-1: was a 500
    "🤖 robot.csv",  # outside the BMP
    'say "hi".csv',  # quotes broke the header
    "a;b=c,d.csv",  # header syntax
    "100%25 done.csv",  # percent signs survive the encoding
    "plain-name_1.csv",
]


@pytest.mark.parametrize("via", ["query", "filename"])
def test_any_unicode_name_uploads_and_downloads_with_an_rfc6266_header(demo, via):
    c, ed = demo.client, demo.as_("editor")
    data = csv_bytes()
    for name in NAMES:
        if via == "query":
            r = c.post(
                f"{API}/trajectories",
                params={"name": name},
                content=data,
                headers=ed | {"content-type": "text/csv"},
            )
        else:
            body, headers = multipart(("file", name, data))
            r = c.post(f"{API}/trajectories", content=body, headers=ed | headers)
        assert r.status_code == 201, (name, r.text)
        assert r.json()["name"] == name
        d = c.get(f"{API}/trajectories/{r.json()['id']}/original", headers=demo.as_("viewer"))
        assert d.status_code == 200 and d.content == data, name
        header = d.headers["content-disposition"]
        assert_safe_header(header)
        assert filename_star(header) == name, header


BAD = ["a\nb.csv", "a\x00b.csv", "tab\there.csv", "esc\x1b[31m.csv", "del\x7f.csv", "rlo\u202egpj.csv"]


def test_control_characters_in_a_name_are_422_naming_the_field(demo):
    c, ed = demo.client, demo.as_("editor")
    data, before = csv_bytes(), count(demo)
    for bad in BAD:
        r = c.post(
            f"{API}/trajectories",
            params={"name": bad},
            content=data,
            headers=ed | {"content-type": "text/csv"},
        )
        assert r.status_code == 422, (bad, r.text)
        err = r.json()["errors"][0]
        first = next(ch for ch in bad if unicodedata.category(ch)[0] == "C")
        assert err["field"] == "name" and f"U+{ord(first):04X}" in err["message"], r.text
        for parts, field in (
            ((("file", "ok.csv", data), ("name", None, bad.encode())), "name"),
            ((("file", bad, data),), "file"),
        ):
            body, headers = multipart(*parts)
            r = c.post(f"{API}/trajectories", content=body, headers=ed | headers)
            assert r.status_code == 422, (bad, field, r.text)
            assert r.json()["errors"][0]["field"] == field, (bad, r.text)
            assert "control character" in r.json()["detail"], r.text
    assert count(demo) == before  # nothing stored


def test_a_name_longer_than_the_column_is_422_not_a_database_error(demo):
    c, ed = demo.client, demo.as_("editor")
    long = "x" * 297 + ".csv"
    r = c.post(
        f"{API}/trajectories",
        params={"name": long},
        content=csv_bytes(),
        headers=ed | {"content-type": "text/csv"},
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "name", r.text
    assert "301 characters" in r.json()["detail"] and "300" in r.json()["detail"]


def test_names_stored_before_the_check_still_download(demo):
    """Rows from before uploads refused such names: written into the database directly."""
    c, ed = demo.client, demo.as_("editor")
    data = csv_bytes()
    r = c.post(f"{API}/trajectories", files={"file": ("x.csv", data, "text/csv")}, headers=ed)
    tid = r.json()["id"]
    odd = ["evil\r\nSet-Cookie: a=b.csv", 'q"uote\ttab.csv', "ü\u2028ñ\x1b.csv", "軌跡\r.csv", "/", ""]
    if demo.settings.is_sqlite:  # PostgreSQL text cannot hold NUL
        odd.append("nul\x00byte.csv")
    for name in odd:
        with demo.db.session() as s:
            s.execute(update(Trajectory).where(Trajectory.id == tid).values(name=name))
        d = c.get(f"{API}/trajectories/{tid}/original", headers=demo.as_("viewer"))
        assert d.status_code == 200 and d.content == data, repr(name)
        header = d.headers["content-disposition"]
        assert_safe_header(header)
        assert filename_star(header) == saved_as(name), (name, header)


def test_the_header_of_a_plain_name_is_the_plain_form():
    """RFC 6266 appendix D: ``filename*`` only where ``filename`` cannot say the name exactly
    (and a plain name's header stays what clients and scripts have been parsing)."""
    assert content_disposition("identification-7.html") == 'attachment; filename="identification-7.html"'
    assert content_disposition("a b.csv", disposition="inline") == 'inline; filename="a b.csv"'
    for name in ('a"b.csv', "ä.csv", "a\\b", "a%b", " lead.csv", "x\n"):
        h = content_disposition(name)
        assert "filename*=UTF-8''" in h, (name, h)
        assert filename_star(h) == saved_as(name), h


def test_identification_files_with_control_characters_are_422_naming_the_field(demo):
    files = synthetic_files()
    for field in ("offset", "logs"):
        for bad in ("off\nset.csv", "nul\x00.csv", "t\tab.csv", "\u202ecsv.exe"):
            names = {"offset": "offset.csv", "logs": "ident.csv"} | {field: bad}
            body, headers = multipart(
                ("offset", names["offset"], files["offset.csv"]),
                ("logs", names["logs"], files["ident.csv"]),
                ("period_s", None, b"5"),
            )
            r = demo.client.post(f"{API}/identifications", content=body, headers=demo.as_("admin") | headers)
            assert r.status_code == 422, (field, bad, r.text)
            assert r.json()["errors"][0]["field"] == field, r.text
            assert "control character" in r.json()["detail"], r.text


# --- file permissions ---------------------------------------------------------------------------


@contextmanager
def umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def mode(path: os.PathLike[str] | str) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_data_directory_database_and_blobs_are_private_to_the_user(tmp_path):
    """A permissive umask (022: world-readable files) must not expose the data: the directory,
    the SQLite file, its -wal/-shm and every blob file and directory are the user's alone."""
    settings = Settings(data_dir=tmp_path / "data")
    with umask(0o022):
        upgrade(settings)
        db = Database(settings)
        from tipover.app import blobs

        with db.session() as s:
            key = blobs.put(s, b"secret trajectory bytes")
            s.execute(select(func.count()).select_from(Trajectory))
            data_dir = settings.data_dir
            files = {p.name: mode(p) for p in data_dir.iterdir() if p.is_file()}
            assert mode(data_dir) == 0o700
            assert {"tipover.sqlite3", "tipover.sqlite3-wal", "tipover.sqlite3-shm"} <= files.keys(), files
            assert set(files.values()) == {0o600}, {k: oct(v) for k, v in files.items()}
            root = data_dir / "blobs"
            assert mode(root) == 0o700 and mode(root / key[:2]) == 0o700
            assert mode(root / key[:2] / key) == 0o600
        db.engine.dispose()


def test_an_existing_readable_data_directory_is_made_private_on_start(tmp_path, caplog):
    data_dir = tmp_path / "data"
    data_dir.mkdir(mode=0o755)
    os.chmod(data_dir, 0o755)
    settings = Settings(data_dir=data_dir)
    with umask(0o022):
        upgrade(settings)
    (data_dir / "tipover.sqlite3").chmod(0o644)  # a database from before the fix
    os.chmod(data_dir, 0o755)
    with umask(0o022), caplog.at_level("WARNING", logger="tipover"):
        db = Database(settings)
        with db.session() as s:
            s.execute(select(func.count()).select_from(Trajectory))
        db.engine.dispose()
    assert mode(data_dir) == 0o700
    assert mode(data_dir / "tipover.sqlite3") == 0o600
    assert any(str(data_dir) in r.getMessage() and "0o755" in r.getMessage() for r in caplog.records), [
        r.getMessage() for r in caplog.records
    ]
