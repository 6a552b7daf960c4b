"""Log-in, sessions, users and API tokens."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Literal

from fastapi import Request, Response
from fastapi.responses import RedirectResponse
from pydantic import BaseModel, Field
from sqlalchemy import select

from tipover.app import audit
from tipover.app.common import Id, Out
from tipover.app.errors import TOO_MANY_LOGINS, Conflict, Forbidden, NotAuthenticated, NotFound, Unprocessable
from tipover.app.gate import api_router
from tipover.app.models import ApiToken, BrowserSession, User, utcnow
from tipover.app.security import (
    SESSION_COOKIE,
    Admin,
    DbDep,
    Principal,
    Reader,
    check_password,
    create_session,
    create_token,
    hash_password,
    login_throttle,
    redeem_login_link,
    sha256,
)

router = api_router(tags=["accounts"])
Role = Literal["viewer", "operator", "editor", "admin"]


class LoginIn(BaseModel):
    username: str = Field(max_length=100)
    password: str = Field(max_length=1000)


class MeOut(Out):
    id: int
    username: str
    role: str
    csrf_token: str | None = None


class UserIn(BaseModel):
    username: str = Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.@-]+$")
    role: Role
    password: str | None = Field(None, min_length=8, max_length=1000)


class UserOut(Out):
    id: int
    username: str
    role: str
    disabled: bool
    created_at: datetime


class TokenIn(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    user_id: Id | None = Field(None, description="admin only: a token for another user")
    expires_at: datetime | None = Field(
        None,
        description="when the token stops working (UTC unless a zone is given).  Admins may omit "
        "it (never expires); other roles make tokens for themselves from a browser session only, "
        "expiring at most TIPOVER_TOKEN_MAX_DAYS (default 90) days ahead, and that when omitted",
    )


class TokenOut(Out):
    id: int
    user_id: int
    name: str
    prefix: str
    created_at: datetime
    revoked_at: datetime | None
    last_used_at: datetime | None
    expires_at: datetime | None = Field(None, description="None: until revoked")


class NewTokenOut(TokenOut):
    token: str = Field(description="shown once; store it now")


def _start_session(request: Request, response: Response, db: DbDep, user: User) -> MeOut:
    settings = request.app.state.settings
    sess, plain = create_session(db, user, settings.session_hours)
    db.commit()
    response.set_cookie(
        SESSION_COOKIE,
        plain,
        max_age=int(settings.session_hours * 3600),
        httponly=True,
        secure=settings.secure_cookies,
        samesite="lax",
        path="/",
    )
    return MeOut(id=user.id, username=user.username, role=user.role, csrf_token=sess.csrf_token)


@router.post("/auth/login", response_model=MeOut, responses=TOO_MANY_LOGINS)
def login(body: LoginIn, request: Request, response: Response, db: DbDep) -> MeOut:
    """A browser session for username and password.  Takes the same time whether or not the
    user exists; throttled (429 with Retry-After) after too many failures for the username or
    from the address (app.security.LoginThrottle), even with the right password."""
    throttle = login_throttle(request.app)
    address = request.client.host if request.client else "unknown"
    throttle.check(body.username, address)
    user = db.scalar(select(User).where(User.username == body.username))
    if not check_password(user, body.password) or user is None:
        throttle.failed(body.username, address)
        raise NotAuthenticated("wrong username or password")
    throttle.succeeded(body.username)
    audit.record(db, user.id, "login", "user", user.id)
    return _start_session(request, response, db, user)


@router.post("/auth/logout", status_code=204)
def logout(request: Request, db: DbDep, who: Reader) -> Response:
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie:
        sess = db.scalar(select(BrowserSession).where(BrowserSession.session_hash == sha256(cookie)))
        if sess is not None:
            db.delete(sess)
            db.commit()
    resp = Response(status_code=204)
    resp.delete_cookie(SESSION_COOKIE, path="/")
    return resp


@router.get("/me", response_model=MeOut)
def me(who: Reader) -> MeOut:
    return MeOut(id=who.user.id, username=who.user.username, role=who.user.role, csrf_token=who.csrf_token)


@router.get("/users", response_model=list[UserOut])
def list_users(db: DbDep, _: Admin) -> list[UserOut]:
    return [UserOut.model_validate(u) for u in db.scalars(select(User).order_by(User.id))]


@router.post("/users", response_model=UserOut, status_code=201)
def create_user(body: UserIn, db: DbDep, who: Admin) -> UserOut:
    if db.scalar(select(User).where(User.username == body.username)) is not None:
        raise Conflict(f"user {body.username!r} exists")
    user = User(
        username=body.username,
        role=body.role,
        password_hash=hash_password(body.password) if body.password else None,
    )
    db.add(user)
    db.flush()
    audit.record(db, who.user.id, "create", "user", user.id, username=user.username, role=user.role)
    db.commit()
    return UserOut.model_validate(user)


@router.get("/tokens", response_model=list[TokenOut])
def list_tokens(db: DbDep, who: Reader) -> list[TokenOut]:
    q = select(ApiToken).order_by(ApiToken.id)
    if not who.can("admin"):
        q = q.where(ApiToken.user_id == who.user.id)
    return [TokenOut.model_validate(t) for t in db.scalars(q)]


def _token_expiry(body: TokenIn, who: Principal, max_days: float) -> datetime | None:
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


@router.post("/tokens", response_model=NewTokenOut, status_code=201)
def new_token(body: TokenIn, request: Request, db: DbDep, who: Reader) -> NewTokenOut:
    """A token for oneself or (admin) another user.  Admins may mint with a token and without
    expiry; other roles only for themselves, from a browser session, expiring within
    ``token_max_days``."""
    expires = _token_expiry(body, who, request.app.state.settings.token_max_days)
    user = who.user
    if body.user_id is not None and body.user_id != who.user.id:
        target = db.get(User, body.user_id)
        if target is None:
            raise NotFound(f"no user {body.user_id}")
        user = target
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
    db.commit()
    return NewTokenOut(**TokenOut.model_validate(tok).model_dump(), token=plain)


@router.delete("/tokens/{token_id}", status_code=204)
def revoke_token(token_id: Id, request: Request, db: DbDep, who: Reader) -> Response:
    tok = db.get(ApiToken, token_id)
    if tok is None or (tok.user_id != who.user.id and not who.can("admin")):
        raise NotFound(f"no token {token_id}")
    if tok.revoked_at is None:
        tok.revoked_at = utcnow()
        audit.record(db, who.user.id, "revoke", "token", tok.id)
        db.commit()
        request.app.state.tokens.clear()  # at once here; other API processes within TOKEN_CACHE_S
    return Response(status_code=204)


login_link_router = api_router(include_in_schema=False)


@login_link_router.get("/login/{token}")
def use_login_link(token: str, request: Request, db: DbDep) -> Response:
    """One-time link printed by ``tipover serve``: starts a session and goes to the dashboard."""
    user = redeem_login_link(db, token)
    if user is None:
        raise NotAuthenticated("this login link is unknown, used or expired: ask an admin for a new one")
    audit.record(db, user.id, "login_link", "user", user.id)
    resp = RedirectResponse("/", status_code=303)
    _start_session(request, resp, db, user)
    return resp
