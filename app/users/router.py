"""Log-in, sessions, users and API tokens."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from fastapi import APIRouter, Request, Response
from fastapi.responses import RedirectResponse
from pydantic import BaseModel, Field
from sqlalchemy import select

from app import audit
from app.common import Id, Out
from app.errors import Conflict, Forbidden, NotAuthenticated, NotFound
from app.models import ApiToken, BrowserSession, User, utcnow
from app.security import (
    SESSION_COOKIE,
    Admin,
    DbDep,
    Reader,
    create_session,
    create_token,
    hash_password,
    redeem_login_link,
    sha256,
    verify_password,
)

router = APIRouter(tags=["accounts"])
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


class TokenOut(Out):
    id: int
    user_id: int
    name: str
    prefix: str
    created_at: datetime
    revoked_at: datetime | None
    last_used_at: datetime | None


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


@router.post("/auth/login", response_model=MeOut)
def login(body: LoginIn, request: Request, response: Response, db: DbDep) -> MeOut:
    user = db.scalar(select(User).where(User.username == body.username))
    if user is None or user.disabled or not verify_password(body.password, user.password_hash):
        raise NotAuthenticated("wrong username or password")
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


@router.post("/tokens", response_model=NewTokenOut, status_code=201)
def new_token(body: TokenIn, db: DbDep, who: Reader) -> NewTokenOut:
    user = who.user
    if body.user_id is not None and body.user_id != who.user.id:
        if not who.can("admin"):
            raise Forbidden("only an admin creates tokens for other users")
        target = db.get(User, body.user_id)
        if target is None:
            raise NotFound(f"no user {body.user_id}")
        user = target
    tok, plain = create_token(db, user, body.name)
    audit.record(db, who.user.id, "create", "token", tok.id, for_user=user.id, name=body.name)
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


login_link_router = APIRouter(include_in_schema=False)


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
