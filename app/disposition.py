"""``Content-Disposition`` for downloads, per RFC 6266 with the RFC 5987 ``filename*``.

A stored name can hold any Unicode (and, before uploads refused them, control characters or
quotes): the plain ``filename`` parameter is an ASCII fallback with every unsafe character
replaced by ``_``, and ``filename*=UTF-8''…`` carries the exact name percent-encoded, which
every current browser prefers.  The header value is therefore always Latin-1 encodable, has no
CR/LF/NUL and no unbalanced quote.
"""

from __future__ import annotations

import re
import unicodedata
from urllib.parse import quote

_UNSAFE_ASCII = re.compile(r'[^A-Za-z0-9!#$&+\-.^_`|~ ()\[\]{},;=@]')


def content_disposition(filename: str, *, disposition: str = "attachment") -> str:
    """The header value for a download named ``filename`` (any Unicode string)."""
    cleaned = "".join(ch for ch in filename if unicodedata.category(ch)[0] != "C")  # no controls
    cleaned = cleaned.replace("/", "_").replace("\\", "_").strip() or "download"
    ascii_name = unicodedata.normalize("NFKD", cleaned).encode("ascii", "ignore").decode("ascii")
    ascii_name = _UNSAFE_ASCII.sub("_", ascii_name).strip()
    if not ascii_name.split(".")[0].strip("_ "):  # nothing left of the stem (e.g. all CJK)
        ascii_name = "download" + ascii_name.lstrip("_ ")
    encoded = quote(cleaned, safe="")
    return f"{disposition}; filename=\"{ascii_name}\"; filename*=UTF-8''{encoded}"
