"""The multipart form of a robot description package upload: the file and the import options."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from tipover.app.errors import Unprocessable
from tipover.app.systems.package import ImportOptions
from tipover.app.trajectories.multipart import parse_multipart

PACKAGE_FIELDS: dict[str, Any] = {
    "file": {"type": "string", "format": "binary", "description": ".zip or .tar.gz: the URDF and its meshes"},
    "contacts": {"type": "string", "description": "links the robot stands on, comma-separated"},
    "urdf": {"type": "string", "description": "the URDF's path in the package (default: its only .urdf)"},
    "base_link": {"type": "string", "description": "the platform frame S_b (default: the URDF's root link)"},
    "hold": {"type": "string", "description": "held joints: JOINT=VALUE,... (rad or m) or a JSON object"},
    "tool": {"type": "string", "description": "the link holding payloads (default: the longest chain's end)"},
    "name": {"type": "string"},
    "warn_alpha_hat": {"type": "number"},
    "warn_margin_mm": {"type": "number"},
    "comment": {"type": "string"},
}


@dataclass(frozen=True)
class PackageForm:
    data: bytes
    filename: str
    options: ImportOptions
    warn_alpha_hat: float | None
    warn_margin_mm: float | None
    comment: str | None


def _bad(field: str, message: str, hint: str | None = None) -> Unprocessable:
    return Unprocessable(f"{field}: {message}", errors=[{"field": field, "message": message, "hint": hint}])


def _number(text: str, field: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise _bad(field, f"expected a number, got {text[:40]!r}") from None
    if not math.isfinite(value):
        raise _bad(field, "expected a finite number")
    return value


def _hold(text: str) -> dict[str, float]:
    text = text.strip()
    if not text:
        return {}
    if text.startswith("{"):
        try:
            obj = json.loads(text)
        except ValueError as e:
            raise _bad("hold", f"not a JSON object ({e})") from None
        if not isinstance(obj, dict):
            raise _bad("hold", "expected a JSON object of joint values")
        return {str(k): _number(str(v), f"hold.{k}") for k, v in obj.items()}
    out = {}
    for item in text.split(","):
        joint, sep, value = item.partition("=")
        if not sep or not joint.strip():
            raise _bad("hold", f"expected JOINT=VALUE, got {item.strip()[:60]!r}", "e.g. hand_thumb_joint=0")
        out[joint.strip()] = _number(value.strip(), f"hold.{joint.strip()}")
    return out


def package_form(body: bytes, content_type: str) -> PackageForm:
    """The upload's fields, checked (422 naming the field)."""
    if content_type.split(";")[0].strip().lower() != "multipart/form-data":
        raise _bad("content-type", "a package is uploaded as multipart/form-data")
    parts = parse_multipart(body, content_type, max_parts=len(PACKAGE_FIELDS) + 1)
    unknown = sorted(set(parts) - set(PACKAGE_FIELDS))
    if unknown:
        raise _bad(unknown[0], "unknown field", f"fields: {', '.join(PACKAGE_FIELDS)}")
    file = parts.get("file")
    if file is None or file.filename is None:
        raise _bad("file", "missing: the package (.zip or .tar.gz) goes in the field 'file'")

    def text(name: str) -> str | None:
        if name not in parts:
            return None
        try:
            value = parts[name].data.decode("utf-8").strip()
        except UnicodeDecodeError:
            raise _bad(name, "not UTF-8 text") from None
        if any(c < " " and c not in "\t" for c in value) or len(value) > 4000:
            raise _bad(name, "control characters or over 4000 characters")
        return value or None

    contacts = [c.strip() for c in (text("contacts") or "").split(",") if c.strip()]
    if not contacts:
        raise _bad("contacts", "name the links the robot stands on (wheels, casters), comma-separated")
    warn = {
        k: (None if (v := text(k)) is None else _number(v, k)) for k in ("warn_alpha_hat", "warn_margin_mm")
    }
    return PackageForm(
        data=file.data,
        filename=file.filename,
        options=ImportOptions(
            contacts=contacts,
            urdf=text("urdf"),
            base_link=text("base_link"),
            hold=_hold(text("hold") or ""),
            tool=text("tool"),
            name=text("name"),
        ),
        warn_alpha_hat=warn["warn_alpha_hat"],
        warn_margin_mm=warn["warn_margin_mm"],
        comment=text("comment"),
    )
