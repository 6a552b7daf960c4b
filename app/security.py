"""Users, roles, API tokens, browser sessions and one-time login links.

Roles and what they may do (``PERMISSIONS``): viewer reads; operator reads and reviews;
editor reads, uploads trajectories and runs analyses (a program editor's token); admin does
everything, including systems, parameter sets, users and tokens.

Secrets (tokens, session ids, login links) are random 256-bit strings; only their SHA-256 is
stored (a fast hash is right for high-entropy secrets).  Passwords use scrypt.  Cookie
sessions need the ``X-CSRF-Token`` header on every state-changing request.

A verified API token is trusted for ``TOKEN_CACHE_S`` without asking the database again
(:class:`TokenCache`; two queries on every request were a quarter of the API's time under the
upload bench): a revocation takes effect at once in the process that made it, and within that
time in the others (several API processes in the scale-out).  A token's ``expires_at`` holds
everywhere at once: the cache forgets a token when it expires.

Logging in costs one scrypt whether or not the user exists (:func:`check_password`), and
failed logins are throttled per username and per client address (:class:`LoginThrottle`).
A one-time login link is consumed by one conditional UPDATE (:func:`redeem_login_link`).
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timedelta
from functools import cache
from typing import Any

from fastapi import Request
from sqlalchemy import select, update
from sqlalchemy.orm import Session

from tipover.app.errors import Forbidden, NotAuthenticated, TooManyRequests
from tipover.app.models import ApiToken, BrowserSession, LoginLink, User, utcnow

ROLES = ("viewer", "operator", "editor", "admin")
PERMISSIONS: dict[str, set[str]] = {
    "viewer": {"read"},
    "operator": {"read", "review"},
    "editor": {"read", "run"},
    "admin": {"read", "review", "run", "admin"},
}
SESSION_COOKIE = "tipover_session"
CSRF_HEADER = "X-CSRF-Token"
TOKEN_PREFIX = "tpv_"


def sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def new_secret() -> str:
    return secrets.token_urlsafe(32)


def hash_password(password: str) -> str:
    salt = secrets.token_bytes(16)
    digest = hashlib.scrypt(password.encode(), salt=salt, n=2**14, r=8, p=1)
    return f"scrypt$16384$8$1${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str | None) -> bool:
    if not stored:
        return False
    _, n, r, p, salt, digest = stored.split("$")
    got = hashlib.scrypt(password.encode(), salt=bytes.fromhex(salt), n=int(n), r=int(r), p=int(p))
    return hmac.compare_digest(got.hex(), digest)


@cache
def _dummy_hash() -> str:
    """A scrypt hash of nothing anyone knows, to verify against when there is no real one."""
    return hash_password(new_secret())


def check_password(user: User | None, password: str) -> bool:
    """True when ``user`` exists, is enabled and has this password.  Costs one scrypt (~40 ms)
    in every case, also for an unknown, disabled or passwordless user, so the answer's time
    does not tell which usernames exist."""
    usable = user is not None and not user.disabled and bool(user.password_hash)
    stored = user.password_hash if usable and user is not None else None
    ok = verify_password(password, stored or _dummy_hash())
    return usable and ok


def create_token(
    db: Session, user: User, name: str, expires_at: datetime | None = None
) -> tuple[ApiToken, str]:
    """A new API token, valid until ``expires_at`` (None: until revoked); the plain text is
    returned once and never stored."""
    plain = TOKEN_PREFIX + new_secret()
    tok = ApiToken(
        user_id=user.id, name=name, token_hash=sha256(plain), prefix=plain[:10], expires_at=expires_at
    )
    db.add(tok)
    db.flush()
    return tok, plain


def create_session(db: Session, user: User, hours: float) -> tuple[BrowserSession, str]:
    plain = new_secret()
    sess = BrowserSession(
        user_id=user.id,
        session_hash=sha256(plain),
        csrf_token=new_secret(),
        expires_at=utcnow() + timedelta(hours=hours),
    )
    db.add(sess)
    db.flush()
    return sess, plain


def create_login_link(db: Session, user: User, minutes: float = 60.0) -> str:
    plain = new_secret()
    db.add(
        LoginLink(user_id=user.id, token_hash=sha256(plain), expires_at=utcnow() + timedelta(minutes=minutes))
    )
    db.flush()
    return plain


def redeem_login_link(db: Session, plain: str) -> User | None:
    """The (enabled) user of an unused, unexpired link, which is now used; else None.

    One conditional UPDATE marks it used, so of N concurrent uses exactly one changes the row:
    PostgreSQL re-checks ``used_at IS NULL`` after waiting for the row's lock, SQLite runs one
    writer at a time (a read first, then a write, let several requests see it unused)."""
    now, token_hash = utcnow(), sha256(plain)
    used = db.execute(
        update(LoginLink)
        .where(LoginLink.token_hash == token_hash, LoginLink.used_at.is_(None), LoginLink.expires_at > now)
        .values(used_at=now)
        .execution_options(synchronize_session=False)
    )
    if used.rowcount != 1:  # type: ignore[attr-defined]
        return None
    user = db.scalar(
        select(User).join(LoginLink, LoginLink.user_id == User.id).where(LoginLink.token_hash == token_hash)
    )
    return None if user is None or user.disabled else user


def _aware(ts: datetime) -> datetime:
    """SQLite returns naive datetimes for timezone-aware columns; they are UTC."""
    from datetime import UTC

    return ts if ts.tzinfo else ts.replace(tzinfo=UTC)


@dataclass(frozen=True)
class Principal:
    """Who is calling, and how (token or cookie session)."""

    user: User
    via: str
    csrf_token: str | None = None

    def can(self, permission: str) -> bool:
        return permission in PERMISSIONS.get(self.user.role, set())


def _detach(db: Session, user: User) -> User:
    """End the authentication's read transaction so the request does not hold a pooled
    connection while it waits (for a form upload, a thread, a ?wait); the user stays usable."""
    db.expunge(user)
    db.rollback()
    return user


TOUCH_EVERY = timedelta(minutes=5)


TOKEN_CACHE_S = 5.0


class TokenCache:
    """Token hash -> (caller's user, time of the check, token's expiry) for ``ttl_s`` seconds,
    and never past the token's ``expires_at``; thread-safe."""

    def __init__(self, ttl_s: float = TOKEN_CACHE_S, max_entries: int = 10_000) -> None:
        self.ttl_s, self.max_entries = ttl_s, max_entries
        self._entries: dict[str, tuple[float, User, datetime | None]] = {}
        self._touched: dict[str, float] = {}
        self._checking: dict[str, threading.Lock] = {}
        self._lock = threading.Lock()

    def lookup(self, token_hash: str, check: Callable[[], tuple[User, datetime | None]]) -> User:
        """The cached user of ``token_hash``, else ``check()`` (which raises for a bad token and
        returns the user and the token's expiry) cached: one check per token at a time, so 100
        first requests with one token make one check, not 100 (they arrived together at the
        upload bench's start)."""
        user = self.get(token_hash)
        if user is not None:
            return user
        with self._lock:
            if len(self._checking) >= self.max_entries:
                self._checking.clear()
            key_lock = self._checking.setdefault(token_hash, threading.Lock())
        with key_lock:
            user = self.get(token_hash)
            if user is None:
                user, expires_at = check()
                self.put(token_hash, user, expires_at)
            return user

    def claim_touch(self, token_hash: str) -> bool:
        """True for one caller per token every ``TOUCH_EVERY``: that one records the last use
        (100 first requests at once all wrote it, one after the other on SQLite's lock)."""
        now = time.monotonic()
        with self._lock:
            if now - self._touched.get(token_hash, -1e18) < TOUCH_EVERY.total_seconds():
                return False
            if len(self._touched) >= self.max_entries:
                self._touched.clear()
            self._touched[token_hash] = now
            return True

    def get(self, token_hash: str) -> User | None:
        """The user of a token checked less than ``ttl_s`` ago and not expired since."""
        with self._lock:
            hit = self._entries.get(token_hash)
        if hit is None or time.monotonic() - hit[0] > self.ttl_s:
            return None
        if hit[2] is not None and utcnow() >= hit[2]:
            return None  # the next check says "expired"
        return hit[1]

    def put(self, token_hash: str, user: User, expires_at: datetime | None = None) -> None:
        with self._lock:
            if len(self._entries) >= self.max_entries:
                self._entries.clear()
            self._entries[token_hash] = (time.monotonic(), user, expires_at)

    def clear(self) -> None:
        """Forget every check (after a revocation or a change of a user)."""
        with self._lock:
            self._entries.clear()
            self._touched.clear()


def _touch(db: Session, tok: ApiToken) -> None:
    """Record when a token was last used, to the nearest few minutes (a write on every request
    would serialise all API calls on SQLite's write lock)."""
    now = utcnow()
    if tok.last_used_at is None or _aware(tok.last_used_at) < now - TOUCH_EVERY:
        db.execute(update(ApiToken).where(ApiToken.id == tok.id).values(last_used_at=now))
        db.commit()


def authenticate(request: Request, db: Session) -> Principal:
    auth = request.headers.get("authorization", "")
    if auth:
        scheme, _, value = auth.partition(" ")
        if scheme.lower() != "bearer" or not value:
            raise NotAuthenticated("use 'Authorization: Bearer <token>'")
        token_hash = sha256(value.strip())
        cache: TokenCache = request.app.state.tokens

        def check() -> tuple[User, datetime | None]:
            tok = db.scalar(select(ApiToken).where(ApiToken.token_hash == token_hash))
            if tok is None or tok.revoked_at is not None:
                raise NotAuthenticated("unknown or revoked API token")
            expires_at = _aware(tok.expires_at) if tok.expires_at is not None else None
            if expires_at is not None and expires_at <= utcnow():
                raise NotAuthenticated(
                    f"this API token expired at {expires_at:%Y-%m-%d %H:%M:%S} UTC: make a new one "
                    "(POST /api/v1/tokens from a browser session, or ask an admin)"
                )
            user = db.get(User, tok.user_id)
            if user is None or user.disabled:
                raise NotAuthenticated("the token's user is disabled")
            if cache.claim_touch(token_hash):
                _touch(db, tok)
            return _detach(db, user), expires_at

        return Principal(cache.lookup(token_hash, check), "token")
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        sess = db.scalar(select(BrowserSession).where(BrowserSession.session_hash == sha256(cookie)))
        if sess is not None and _aware(sess.expires_at) > utcnow():
            user = db.get(User, sess.user_id)
            if user is not None and not user.disabled:
                if request.method not in ("GET", "HEAD", "OPTIONS"):
                    sent = request.headers.get(CSRF_HEADER, "")
                    if not hmac.compare_digest(sent, sess.csrf_token):
                        raise Forbidden(f"missing or wrong {CSRF_HEADER} header for a cookie session")
                return Principal(_detach(db, user), "session", sess.csrf_token)
    raise NotAuthenticated("log in or send 'Authorization: Bearer <token>'")


class LoginThrottle:
    """Failed logins in a sliding window of ``settings.login_window_s`` seconds, per username
    and per client address: once a username has ``login_max_failures_per_user`` failures in
    the window, or an address ``login_max_failures_per_address``, every login attempt for that
    username or from that address gets 429 with ``Retry-After`` (also with the right password:
    the throttle is checked before the password) until enough failures leave the window.
    Unknown usernames count like known ones.  A successful login forgets its username's
    failures.  Thread-safe.

    **In memory, per API process**: a restart forgets it, and with several API processes (the
    scale-out) each has its own counts, so the limits apply per process.  The address is the
    TCP peer's (behind a reverse proxy: the proxy's, unless uvicorn is told to trust
    ``X-Forwarded-For``)."""

    MAX_KEYS = 100_000  # beyond this the oldest keys are dropped (bounded memory under a flood)

    def __init__(self, settings: Any) -> None:
        self.settings = settings  # read on every call, so a changed limit applies at once
        self._failures: dict[tuple[str, str], deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, key: tuple[str, str], now: float) -> deque[float]:
        times = self._failures.get(key) or deque()
        while times and times[0] <= now - self.settings.login_window_s:
            times.popleft()
        return times

    def check(self, username: str, address: str) -> None:
        """Raise :class:`TooManyRequests` when this username or address is throttled."""
        now, window = time.monotonic(), self.settings.login_window_s
        limits = (
            (("user", username), self.settings.login_max_failures_per_user, "for this username"),
            (("address", address), self.settings.login_max_failures_per_address, "from your address"),
        )
        with self._lock:
            for key, limit, where in limits:
                times = self._recent(key, now)
                if len(times) >= limit:
                    wait = times[len(times) - limit] + window - now  # until one fewer than the limit
                    raise TooManyRequests(
                        f"too many failed logins {where} ({len(times)} in {window:g} s): try again in "
                        f"{max(1, round(wait))} s, or ask an admin (`tipover user password NAME`)",
                        retry_after_s=wait,
                    )

    def failed(self, username: str, address: str) -> None:
        """Count a failed login."""
        now = time.monotonic()
        with self._lock:
            for key in (("user", username), ("address", address)):
                times = self._recent(key, now)
                times.append(now)
                self._failures.pop(key, None)
                self._failures[key] = times  # newest last: the oldest keys go first below
            while len(self._failures) > self.MAX_KEYS:
                del self._failures[next(iter(self._failures))]

    def succeeded(self, username: str) -> None:
        """Forget a username's failures (its address's stay counted)."""
        with self._lock:
            self._failures.pop(("user", username), None)


_THROTTLE_LOCK = threading.Lock()


def login_throttle(app: Any) -> LoginThrottle:
    """The app's :class:`LoginThrottle` (made on first use, from ``app.state.settings``)."""
    throttle = getattr(app.state, "login_throttle", None)
    if throttle is None:
        with _THROTTLE_LOCK:
            throttle = getattr(app.state, "login_throttle", None)
            if throttle is None:
                throttle = app.state.login_throttle = LoginThrottle(app.state.settings)
    return throttle


def check_permission(principal: Principal, permissions: tuple[str, ...]) -> Principal:
    if not any(principal.can(p) for p in permissions):
        needs = " or ".join(repr(p) for p in permissions)
        raise Forbidden(f"role {principal.user.role!r} may not do this (needs {needs})")
    return principal


def admit(request: Request, permissions: tuple[str, ...]) -> Principal:
    """Authenticate the caller of ``request`` and check it holds one of ``permissions``, in a
    session of its own (the gate calls this, in a worker thread, before any body is read)."""
    with request.app.state.db.sessions() as db:
        try:
            return check_permission(authenticate(request, db), permissions)
        finally:
            db.rollback()
