from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field

from tipover.app.common import Id, Out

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
