"""Robot description packages: a ``.zip`` or ``.tar.gz`` with a URDF and its meshes.

An upload is hostile until proven otherwise.  :func:`unpack` writes only regular files, under
names that stay inside the target directory (no absolute paths, no ``..``, no drive letters,
no links or devices), at most :data:`MAX_FILES` files and :data:`MAX_BYTES` bytes *as read*
(a member's declared size is not trusted: a bomb stops at the limit), and refuses anything
else with a 422 naming the member.  :func:`import_package` then imports the URDF with
``package://NAME/...`` resolved inside the package (:func:`package_dirs`), as
``tipover system from-urdf`` does, and records the package-relative options in the system
document's ``source``.  The package's bytes are stored once as a blob (its SHA-256 the key);
:func:`unpacked` gives a process-wide unpacked copy for the 3D scene's meshes.
"""

from __future__ import annotations

import atexit
import io
import lzma
import shutil
import tarfile
import tempfile
import threading
import zipfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO, Any

from tipover.app.errors import Unprocessable
from tipover.core.errors import InputError
from tipover.core.model.urdf import system_from_urdf

MAX_FILES = 5000
MAX_BYTES = 256 * 1024 * 1024
"""Unpacked size limit (bytes read, not declared), and the number of files."""
_CHUNK = 1 << 20
_UNREADABLE = (
    zipfile.BadZipFile, tarfile.TarError, EOFError, OSError, RuntimeError, NotImplementedError, zlib.error,
    lzma.LZMAError, ValueError,
)  # fmt: skip
"""What a damaged, encrypted or oddly compressed archive raises while it is read."""


def _refuse(message: str, field: str = "file", hint: str | None = None) -> Unprocessable:
    return Unprocessable(
        message, errors=[{"field": field, "message": message, **({"hint": hint} if hint else {})}]
    )


def _safe_name(name: str) -> PurePosixPath:
    """The member's relative path, or a 422 when it could land outside the target."""
    p = PurePosixPath(name.replace("\\", "/"))
    if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":") or ".." in p.parts or not p.parts:
        raise _refuse(f"package member {name!r} would be written outside the package (absolute or '..')")
    if any(c < " " for c in name):
        raise _refuse(f"package member {name!r} has a control character in its name")
    return p


class _Budget:
    def __init__(self) -> None:
        self.files = 0
        self.bytes = 0

    def count(self, name: str) -> None:
        self.files += 1
        if self.files > MAX_FILES:
            raise _refuse(f"the package has more than {MAX_FILES} files and folders (at member {name!r})")

    def copy(self, src: IO[bytes], dst: Path, name: str) -> None:
        self.count(name)
        dst.parent.mkdir(parents=True, exist_ok=True)
        with open(dst, "xb") as out:
            while chunk := src.read(_CHUNK):
                self.bytes += len(chunk)
                if self.bytes > MAX_BYTES:
                    limit = f"{MAX_BYTES // (1024 * 1024)} MiB"
                    raise _refuse(
                        f"the package unpacks to more than {limit} (at member {name!r})",
                        hint="leave out what the robot model does not need (textures, docs, bags)",
                    )
                out.write(chunk)


def _zip_members(data: bytes) -> Iterator[tuple[str, bool, IO[bytes] | None]]:
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        for info in z.infolist():
            mode = (info.external_attr >> 16) & 0o170000
            if mode and mode not in (0o100000, 0o040000):
                raise _refuse(f"package member {info.filename!r} is a link or a device, not a file")
            if info.is_dir():
                yield info.filename, True, None
                continue
            with z.open(info) as f:
                yield info.filename, False, f


def _tar_members(data: bytes) -> Iterator[tuple[str, bool, IO[bytes] | None]]:
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:*") as t:
        for m in t:
            if m.isdir():
                yield m.name, True, None
            elif m.isreg():
                f = t.extractfile(m)
                assert f is not None
                yield m.name, False, f
            else:
                raise _refuse(f"package member {m.name!r} is a link or a device, not a file")


def unpack(data: bytes, target: Path) -> None:
    """Unpack a ``.zip`` or ``.tar(.gz|.bz2|.xz)`` into the empty directory ``target``."""
    if data[:4] == b"PK\x03\x04":
        members = _zip_members(data)
    else:
        members = _tar_members(data)
    budget = _Budget()
    name = ""
    try:
        for name, is_dir, stream in members:
            rel = _safe_name(name)
            if is_dir:
                budget.count(name)
                (target / rel).mkdir(parents=True, exist_ok=True)
            else:
                assert stream is not None
                budget.copy(stream, target / rel, name)
    except FileExistsError:
        raise _refuse(
            f"package member {name!r} clashes with another one (it appears twice, or a file stands where "
            "its folder would be)"
        ) from None
    except _UNREADABLE as e:  # the reason without the server's paths (an OSError names them)
        reason = type(e).__name__ if isinstance(e, OSError) else str(e)[:200]
        where = f" at member {name!r}" if name else ""
        raise _refuse(
            f"not a readable .zip or .tar.gz robot description package{where} ({reason})",
            hint="pack the description folder with `zip -r` or `tar czf` (no encryption)",
        ) from None


def package_dirs(root: Path) -> list[Path]:
    """Where ``package://NAME/...`` is looked up, first match wins: the package's top
    directory, each directory holding a ROS package (a ``package.xml``) one level up from
    it, and the top-level folders (an archive of one folder that holds the packages)."""
    dirs = [root]
    for xml in sorted(root.rglob("package.xml")):
        parent = xml.parent.parent
        if parent not in dirs:
            dirs.append(parent)
    dirs += [d for d in sorted(root.iterdir()) if d.is_dir() and d not in dirs]
    return dirs


def find_urdf(root: Path, urdf: str | None) -> Path:
    """The URDF inside the package: ``urdf`` (a package-relative path) or the only ``*.urdf``."""
    if urdf:
        path = root / _safe_name(urdf)
        if not path.is_file():
            raise _refuse(f"the package has no file {urdf!r}", field="urdf")
        return path
    found = sorted(p for p in root.rglob("*.urdf") if p.is_file())
    if not found:
        xacro = [str(p.relative_to(root)) for p in root.rglob("*.xacro")][:3]
        raise _refuse(
            "the package holds no .urdf file",
            field="urdf",
            hint="expand xacro first (`xacro robot.urdf.xacro > robot.urdf`)" if xacro else None,
        )
    if len(found) > 1:
        names = ", ".join(str(p.relative_to(root)) for p in found[:10])
        raise _refuse(
            f"the package holds {len(found)} URDFs ({names})", field="urdf", hint="name one in 'urdf'"
        )
    return found[0]


@dataclass(frozen=True)
class ImportOptions:
    """``tipover system from-urdf``'s options, package-relative."""

    contacts: list[str]
    urdf: str | None = None
    base_link: str | None = None
    hold: dict[str, float] | None = None
    tool: str | None = None
    name: str | None = None


def import_package(data: bytes, options: ImportOptions) -> dict[str, Any]:
    """The system document of the package's URDF (422 with the URDF element on bad input)."""
    with tempfile.TemporaryDirectory(prefix="tipover-package-") as tmp:
        root = Path(tmp)
        unpack(data, root)
        path = find_urdf(root, options.urdf)
        dirs = package_dirs(root)
        try:
            doc = system_from_urdf(
                path,
                contacts=options.contacts,
                base_link=options.base_link,
                hold=options.hold or {},
                package_dirs=dirs,
                name=options.name,
                tool=options.tool,
            )
        except InputError as e:  # name the URDF by its place in the package, never a server path
            hide = (str(root.resolve()) + "/", str(root) + "/")
            message, hint = e.message, e.hint
            for prefix in hide:
                message, hint = message.replace(prefix, ""), hint and hint.replace(prefix, "")
            raise InputError(
                message,
                source=str(path.relative_to(root)),
                row=e.row,
                column=e.column,
                field=e.field,
                hint=hint,
            ) from None
        source = dict(doc.get("source") or {})
        source["urdf"] = str(path.relative_to(root))
        source["package_dirs"] = [str(d.relative_to(root)) or "." for d in dirs]
        doc["source"] = source
        return doc


_unpacked: dict[str, Path] = {}
_unpacked_lock = threading.Lock()


def unpacked(key: str, data: bytes) -> Path:
    """A process-wide unpacked copy of the package blob ``key`` (made once, removed at exit)."""
    with _unpacked_lock:
        if key in _unpacked and _unpacked[key].is_dir():
            return _unpacked[key]
        root = Path(tempfile.mkdtemp(prefix=f"tipover-package-{key[:12]}-"))
        try:
            unpack(data, root)
        except Exception:
            shutil.rmtree(root, ignore_errors=True)
            raise
        _unpacked[key] = root
        return root


def _cleanup() -> None:  # pragma: no cover - at interpreter exit
    for root in _unpacked.values():
        shutil.rmtree(root, ignore_errors=True)


atexit.register(_cleanup)
