"""What a browser would load from a page: its HTML's ``src``/``href``, every ES module's import
specifiers (recursively), every stylesheet's ``url(...)`` and ``@import``."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from html.parser import HTMLParser
from urllib.parse import urljoin, urlsplit

import httpx

# an ES module's static imports and re-exports, side-effect imports and dynamic imports
_FROM = re.compile(r"^\s*(?:import|export)\b[^;]*?\bfrom\s*([\"'])(.+?)\1", re.M)
_BARE = re.compile(r"^\s*import\s*([\"'])(.+?)\1", re.M)
_DYNAMIC = re.compile(r"\bimport\(\s*([\"'`])(.+?)\1\s*\)")
_CSS_URL = re.compile(r"""url\(\s*(["']?)([^"')]+)\1\s*\)|@import\s+(["'])(.+?)\3""")
_SKIP = ("data:", "blob:", "about:", "mailto:", "javascript:", "#")
KIND_TYPE = {"module": "javascript", "script": "javascript", "style": "text/css", "page": "text/html"}


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[tuple[str, str]] = []  # (reference, kind)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if tag == "script" and a.get("src"):
            self.refs.append((a["src"], "module" if a.get("type") == "module" else "script"))
        elif tag == "link" and a.get("href"):
            self.refs.append((a["href"], "style" if "stylesheet" in a.get("rel", "") else "other"))
        elif tag == "a" and a.get("href"):
            self.refs.append((a["href"], "link"))  # a page, the spec: followed if HTML
        elif tag in ("img", "iframe", "source") and a.get("src"):
            self.refs.append((a["src"], "other"))


def module_imports(text: str) -> list[str]:
    """The specifiers an ES module imports (dynamic ones as written, template literals too)."""
    found = [m[2] for rx in (_FROM, _BARE, _DYNAMIC) for m in rx.finditer(text)]
    return list(dict.fromkeys(found))


def css_refs(text: str) -> list[str]:
    return [(m[2] or m[4]).strip() for m in _CSS_URL.finditer(text)]


@dataclass
class Crawl:
    client: httpx.Client
    base: str  # http://host:port
    # the URLs a template-literal import (``./pages/${name}.js``) can mean, from the files served
    expand: Callable[[str], list[str]]
    seen: dict[str, int] = field(default_factory=dict)  # URL path -> status
    problems: list[str] = field(default_factory=list)

    def run(self, *starts: str) -> None:
        queue = [(s, "page") for s in starts]
        while queue:
            path, kind = queue.pop()
            if path in self.seen:
                continue
            r = self.client.get(self.base + path)
            self.seen[path] = r.status_code
            if r.status_code != 200:
                self.problems.append(f"{path} ({kind}): {r.status_code}")
                continue
            ctype = r.headers.get("content-type", "")
            if kind in KIND_TYPE and KIND_TYPE[kind] not in ctype:
                self.problems.append(f"{path} ({kind}): content-type {ctype!r}")
            queue += [(u, k) for u, k in self.refs(path, kind, ctype, r.text) if u not in self.seen]

    def refs(self, path: str, kind: str, ctype: str, text: str) -> list[tuple[str, str]]:
        if "text/html" in ctype:
            parser = _Refs()
            parser.feed(text)
            found = parser.refs
        elif kind == "module":
            found = []
            for spec in module_imports(text):
                if not spec.startswith(("./", "../", "/")):
                    self.problems.append(f"{path}: bare import specifier {spec!r} (no import map)")
                elif "${" in spec:
                    urls = self.expand(urljoin(path, spec))
                    if not urls:
                        self.problems.append(f"{path}: dynamic import {spec!r} matches no served file")
                    found += [(u, "module") for u in urls]
                else:
                    found.append((spec, "module"))
        elif kind == "style":
            found = [(u, "style" if u.endswith(".css") else "other") for u in css_refs(text)]
        else:  # classic scripts (the npm bundles), images: nothing they load is a file of ours
            found = []
        out = []
        for ref, k in found:
            if ref.startswith(_SKIP):
                continue
            url = urlsplit(urljoin(self.base + path, ref))
            if f"{url.scheme}://{url.netloc}" != self.base:
                self.problems.append(f"{path}: loads {ref!r} from another origin")
                continue
            out.append((url.path + (f"?{url.query}" if url.query else ""), k))
        return out
