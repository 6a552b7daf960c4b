"""Users, their browser sessions and API tokens, as the account routes change them (with the
audit log); the secrets themselves are app.security's."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from tipover.app import audit
from tipover.app.common import fetch
from tipover.app.errors import Conflict, Forbidden, NotFound, Unprocessable
from tipover.app.models import ApiToken, BrowserSession, User, utcnow
from tipover.app.security import Principal, create_token, hash_password, sha256
from tipover.app.users.schemas import TokenIn, UserIn


def by_name(db: Session, username: str) -> User | None:
    return db.scalar(select(User).where(User.username == username))


def end_session(db: Session, cookie: str) -> bool:
    """Forget the browser session of this cookie (not committed here); False when there is none."""
    sess = db.scalar(select(BrowserSession).where(BrowserSession.session_hash == sha256(cookie)))
    if sess is None:
        return False
    db.delete(sess)
    return True


def all_users(db: Session) -> list[User]:
    return list(db.scalars(select(User).order_by(User.id)))


def create_user(db: Session, body: UserIn, by: int) -> User:
    """A new user (not committed here); 409 when the name is taken."""
    if by_name(db, body.username) is not None:
        raise Conflict(f"user {body.username!r} exists")
    user = User(
        username=body.username,
        role=body.role,
        password_hash=hash_password(body.password) if body.password else None,
    )
    return audit.added(db, user, by, "create", "user", username=user.username, role=user.role)


def tokens_of(db: Session, who: Principal) -> list[ApiToken]:
    """The caller's tokens; an admin's: everyone's."""
    query = select(ApiToken).order_by(ApiToken.id)
    if not who.can("admin"):
        query = query.where(ApiToken.user_id == who.user.id)
    return list(db.scalars(query))


def token_expiry(body: TokenIn, who: Principal, max_days: float) -> datetime | None:
    """When the new token expires (None: never), or why the caller may not make it."""
    now = utcnow()
    expires = body.expires_at
    if expires is not None:
        expires = expires if expires.tzinfo else expires.replace(tzinfo=UTC)
        if expires <= now:
            raise Unprocessable(
                "expires_at is not in the future: give a later time, or omit it",
                errors=[{"field": "body.expires_at", "message": "must be in the future"}],
            )
        try:
            expires = expires.astimezone(UTC)  # stored as UTC (SQLite keeps no zone)
        except OverflowError:
            raise Unprocessable(
                "expires_at is beyond the year 9999 in UTC: give an earlier time, or omit it",
                errors=[{"field": "body.expires_at", "message": "out of range"}],
            ) from None
    if who.can("admin"):
        return expires
    if body.user_id is not None and body.user_id != who.user.id:
        raise Forbidden("only an admin creates tokens for other users")
    if who.via != "session":
        raise Forbidden(
            f"a {who.user.role} creates API tokens from a browser session (log in on the dashboard), "
            "not with another token; or ask an admin for one"
        )
    latest = now + timedelta(days=max_days)
    if expires is not None and expires > latest:
        msg = f"at most {max_days:g} days ahead ({latest:%Y-%m-%d %H:%M} UTC) for a {who.user.role}"
        raise Unprocessable(
            f"expires_at may be {msg}: give an earlier time, or ask an admin for a longer-lived token",
            errors=[{"field": "body.expires_at", "message": msg}],
        )
    return expires or latest


def new_token(db: Session, body: TokenIn, who: Principal, max_days: float) -> tuple[ApiToken, str]:
    """A token for the caller or (admin) another user, and its plain text (not committed
    here); expiring as :func:`token_expiry` says."""
    expires = token_expiry(body, who, max_days)
    user = who.user
    if body.user_id is not None and body.user_id != who.user.id:
        user = fetch(db, User, body.user_id, "user")
    tok, plain = create_token(db, user, body.name, expires)
    audit.record(
        db,
        who.user.id,
        "create",
        "token",
        tok.id,
        for_user=user.id,
        name=body.name,
        expires_at=expires.isoformat() if expires else None,
    )
    return tok, plain


def revoke_token(db: Session, token_id: int, who: Principal) -> bool:
    """Revoke a token of the caller's (an admin: anyone's; not committed here); False when it
    was revoked already.  404 for a token the caller may not see."""
    tok = db.get(ApiToken, token_id)
    if tok is None or (tok.user_id != who.user.id and not who.can("admin")):
        raise NotFound(f"no token {token_id}")
    if tok.revoked_at is not None:
        return False
    tok.revoked_at = utcnow()
    audit.record(db, who.user.id, "revoke", "token", tok.id)
    return True
