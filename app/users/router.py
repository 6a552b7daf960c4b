"""Log-in, sessions, users and API tokens."""

from __future__ import annotations

from fastapi import Request, Response
from fastapi.responses import RedirectResponse

from tipover.app import audit
from tipover.app.common import Id
from tipover.app.deps import DB, Admin, Reader
from tipover.app.errors import TOO_MANY_LOGINS, NotAuthenticated
from tipover.app.gate import api_router
from tipover.app.models import User
from tipover.app.security import (
    SESSION_COOKIE,
    check_password,
    create_session,
    login_throttle,
    redeem_login_link,
)
from tipover.app.users import service
from tipover.app.users.schemas import LoginIn, MeOut, NewTokenOut, TokenIn, TokenOut, UserIn, UserOut

router = api_router(tags=["accounts"])


def _start_session(request: Request, response: Response, db: DB, user: User) -> MeOut:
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
def login(body: LoginIn, request: Request, response: Response, db: DB) -> MeOut:
    """A browser session for username and password.  Takes the same time whether or not the
    user exists; throttled (429 with Retry-After) after too many failures for the username or
    from the address (app.security.LoginThrottle), even with the right password."""
    throttle = login_throttle(request.app)
    address = request.client.host if request.client else "unknown"
    throttle.check(body.username, address)
    user = service.by_name(db, body.username)
    if not check_password(user, body.password) or user is None:
        throttle.failed(body.username, address)
        raise NotAuthenticated("wrong username or password")
    throttle.succeeded(body.username)
    audit.record(db, user.id, "login", "user", user.id)
    return _start_session(request, response, db, user)


@router.post("/auth/logout", status_code=204)
def logout(request: Request, db: DB, who: Reader) -> Response:
    cookie = request.cookies.get(SESSION_COOKIE)
    if cookie and service.end_session(db, cookie):
        db.commit()
    resp = Response(status_code=204)
    resp.delete_cookie(SESSION_COOKIE, path="/")
    return resp


@router.get("/me", response_model=MeOut)
def me(who: Reader) -> MeOut:
    return MeOut(id=who.user.id, username=who.user.username, role=who.user.role, csrf_token=who.csrf_token)


@router.get("/users", response_model=list[UserOut])
def list_users(db: DB, _: Admin) -> list[UserOut]:
    return [UserOut.model_validate(u) for u in service.all_users(db)]


@router.post("/users", response_model=UserOut, status_code=201)
def create_user(body: UserIn, db: DB, who: Admin) -> UserOut:
    user = service.create_user(db, body, who.user.id)
    db.commit()
    return UserOut.model_validate(user)


@router.get("/tokens", response_model=list[TokenOut])
def list_tokens(db: DB, who: Reader) -> list[TokenOut]:
    return [TokenOut.model_validate(t) for t in service.tokens_of(db, who)]


@router.post("/tokens", response_model=NewTokenOut, status_code=201)
def new_token(body: TokenIn, request: Request, db: DB, who: Reader) -> NewTokenOut:
    """A token for oneself or (admin) another user.  Admins may mint with a token and without
    expiry; other roles only for themselves, from a browser session, expiring within
    ``token_max_days``."""
    tok, plain = service.new_token(db, body, who, request.app.state.settings.token_max_days)
    db.commit()
    return NewTokenOut(**TokenOut.model_validate(tok).model_dump(), token=plain)


@router.delete("/tokens/{token_id}", status_code=204)
def revoke_token(token_id: Id, request: Request, db: DB, who: Reader) -> Response:
    if service.revoke_token(db, token_id, who):
        db.commit()
        request.app.state.tokens.clear()  # at once here; other API processes within TOKEN_CACHE_S
    return Response(status_code=204)


login_link_router = api_router(include_in_schema=False)


@login_link_router.get("/login/{token}")
def use_login_link(token: str, request: Request, db: DB) -> Response:
    """One-time link printed by ``tipover serve``: starts a session and goes to the dashboard."""
    user = redeem_login_link(db, token)
    if user is None:
        raise NotAuthenticated("this login link is unknown, used or expired: ask an admin for a new one")
    audit.record(db, user.id, "login_link", "user", user.id)
    resp = RedirectResponse("/", status_code=303)
    _start_session(request, resp, db, user)
    return resp
