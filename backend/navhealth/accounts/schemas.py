"""Request and response bodies of the accounts endpoints."""

from __future__ import annotations

from pydantic import BaseModel


class LoginIn(BaseModel):
    username: str
    password: str


class SessionOut(BaseModel):
    user: str
    username: str
    role: str
    org: str
    csrf_token: str


class WhoAmI(BaseModel):
    org: str
    kind: str
    id: str
    name: str
    permissions: list[str]
