"""``tipover user``: accounts from the command line (security issue 12, item 13).

- ``tipover user create NAME --role ROLE``: a user without a password;
- ``tipover user password NAME [--stdin]``: set or reset a password (asked twice on the
  terminal, or one line from standard input with ``--stdin``; at least 8 characters);
- ``tipover user login-link NAME [--minutes M] [--base-url URL]``: print a fresh one-time login
  link (an admin who lost the first start's link gets back in with it); the link starts with
  ``--base-url``, else ``TIPOVER_PUBLIC_URL``, else http://127.0.0.1:8000.

Whoever can run these can read the database anyway (they act on ``TIPOVER_DATA_DIR`` /
``TIPOVER_DATABASE_URL`` directly, no login needed).  Bad input: exit code 2 and one line on
stderr saying what is wrong and how to fix it.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from tipover.core.cli.arguments import EXIT_INPUT, positive_number

ROLES = ("viewer", "operator", "editor", "admin")  # as app.security.ROLES (not imported: slow)
USERNAME = re.compile(r"^[A-Za-z0-9_.@-]{1,100}$")  # as the API's UserIn
MIN_PASSWORD, MAX_PASSWORD = 8, 1000  # characters, as the API
DEFAULT_BASE_URL = "http://127.0.0.1:8000"
WILDCARD_HOSTS = {"0.0.0.0": "127.0.0.1", "::": "::1", "": "127.0.0.1", "[::]": "::1"}
"""Addresses that mean "every interface" (no browser opens them), and what to link to instead."""


class CommandError(Exception):
    """What is wrong, as one line for stderr (exit code 2)."""


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def link_base(public_url: str | None, host: str, port: int) -> tuple[str, str | None]:
    """The address printed links of ``tipover serve --host HOST --port PORT`` start with, and a
    note to print with them (None: nothing to say).

    ``public_url`` (``TIPOVER_PUBLIC_URL``) when set; else ``http://HOST:PORT``, except that a
    server bound to every interface (0.0.0.0, ::) gets a loopback address, which a browser on
    this machine can open, and a note naming TIPOVER_PUBLIC_URL for the address others use."""
    if public_url:
        return public_url.rstrip("/"), None
    if host in WILDCARD_HOSTS:
        base = f"http://{_url_host(WILDCARD_HOSTS[host])}:{port}"
        import socket

        note = (
            f"bound to every interface ({host or '0.0.0.0'}): the links below use "
            f"{WILDCARD_HOSTS[host]}, which opens on this machine; from another one use this "
            f"machine's name or address (e.g. http://{socket.gethostname()}:{port}), or set "
            "TIPOVER_PUBLIC_URL to the address browsers use to have the links printed with it"
        )
        return base, note
    return f"http://{_url_host(host)}:{port}", None


def login_link_hint(base: str, data_dir: str | None) -> str:
    """What ``tipover serve`` prints on a start that made no link: how to get one."""
    cmd = "tipover user login-link admin"
    if base.rstrip("/") != DEFAULT_BASE_URL:
        cmd += f" --base-url {base}"
    if data_dir:
        cmd += f" --data-dir {data_dir}"
    return f"log in with your password, or get a one-time login link: {cmd}"


def _settings(args: argparse.Namespace) -> Any:
    from tipover.app.config import Settings

    return Settings(**({"data_dir": args.data_dir} if getattr(args, "data_dir", None) else {}))


@contextmanager
def _session(args: argparse.Namespace) -> Iterator[Any]:
    """A committed-on-success session on the migrated database of ``args``/the environment."""
    from tipover.app.db import Database, check_migrated

    settings = _settings(args)
    db = Database(settings)
    try:
        check_migrated(db.engine, settings.sqlalchemy_url)
        with db.session() as s:
            yield s
    finally:
        db.engine.dispose()


def _user(s: Any, name: str) -> Any:
    from sqlalchemy import select

    from tipover.app.models import User

    user = s.scalar(select(User).where(User.username == name))
    if user is None:
        raise CommandError(f"no user {name!r}: create it with `tipover user create {name} --role ROLE`")
    return user


def create_user(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from tipover.app.audit import record
    from tipover.app.models import User

    if not USERNAME.match(args.name):
        raise CommandError(f"invalid username {args.name!r}: 1-100 of A-Z a-z 0-9 _ . @ -")
    with _session(args) as s:
        existing = s.scalar(select(User).where(User.username == args.name))
        if existing is not None:
            raise CommandError(
                f"user {args.name!r} exists (role {existing.role}): "
                f"set its password with `tipover user password {args.name}`"
            )
        user = User(username=args.name, role=args.role)
        s.add(user)
        s.flush()
        record(s, None, "create", "user", user.id, username=user.username, role=user.role, via="cli")
    print(
        f"created user {args.name!r} ({args.role}): set a password with `tipover user password "
        f"{args.name}`, or give them a link from `tipover user login-link {args.name}`"
    )
    return 0


def _read_password(name: str, from_stdin: bool) -> str:
    """The new password: one line of stdin, or typed twice on the terminal."""
    if from_stdin:
        return sys.stdin.readline().removesuffix("\n").removesuffix("\r")
    if not sys.stdin.isatty():
        raise CommandError("no terminal to ask the password on: pipe it in with --stdin")
    import getpass

    first = getpass.getpass(f"New password for {name}: ")
    if first != getpass.getpass("Repeat the password: "):
        raise CommandError("the two passwords differ: run the command again")
    return first


def set_password(args: argparse.Namespace) -> int:
    from tipover.app.audit import record
    from tipover.app.security import hash_password

    with _session(args) as s:
        user = _user(s, args.name)  # before asking: no password typed for nothing
        password = _read_password(args.name, args.stdin)
        if not MIN_PASSWORD <= len(password) <= MAX_PASSWORD:
            raise CommandError(
                f"a password needs {MIN_PASSWORD} to {MAX_PASSWORD} characters, this one has "
                f"{len(password)}: choose another"
            )
        user.password_hash = hash_password(password)
        record(s, None, "password", "user", user.id, via="cli")
    print(f"password set for {args.name!r}")
    return 0


def login_link(args: argparse.Namespace) -> int:
    from tipover.app.audit import record
    from tipover.app.security import create_login_link

    with _session(args) as s:
        user = _user(s, args.name)
        if user.disabled:
            raise CommandError(f"user {args.name!r} is disabled: an admin must enable it first")
        plain = create_login_link(s, user, minutes=args.minutes)
        record(s, None, "create", "login_link", user.id, minutes=args.minutes, via="cli")
    base = args.base_url or _settings(args).public_url or DEFAULT_BASE_URL
    print(f"{base.rstrip('/')}/login/{plain}")
    print(f"one-time link for {args.name!r}, valid {args.minutes:g} min", file=sys.stderr)
    return 0


def _guarded(run: Any) -> Any:
    def call(args: argparse.Namespace) -> int:
        try:
            return int(run(args))
        except CommandError as e:
            print(f"tipover: error: {e}", file=sys.stderr)
            return EXIT_INPUT

    return call


def add_user_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """The ``user`` sub-command and its actions."""
    u = sub.add_parser("user", help="accounts: create, set a password, print a one-time login link")
    actions = u.add_subparsers(dest="action", required=True)
    c = actions.add_parser("create", help="a user without a password")
    c.add_argument("name")
    c.add_argument("--role", required=True, choices=ROLES)
    c.set_defaults(run=_guarded(create_user))
    p = actions.add_parser("password", help="set or reset a user's password")
    p.add_argument("name")
    p.add_argument("--stdin", action="store_true", help="read it as one line from stdin (default: ask twice)")
    p.set_defaults(run=_guarded(set_password))
    ln = actions.add_parser("login-link", help="print a fresh one-time login link")
    ln.add_argument("name")
    ln.add_argument("--minutes", type=positive_number, default=60.0, help="valid for (default 60)")
    ln.add_argument(
        "--base-url", help=f"the service's URL (default: TIPOVER_PUBLIC_URL, else {DEFAULT_BASE_URL})"
    )
    ln.set_defaults(run=_guarded(login_link))
    for a in (c, p, ln):
        a.add_argument("--data-dir", help="override TIPOVER_DATA_DIR")
