"""Accounts service: organisations, users, API keys, authentication (session first)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

from sqlalchemy import select
from sqlalchemy.orm import Session

from navhealth.db import utcnow
from navhealth.errors import Conflict, InvalidInput, NotFound

from . import security
from .models import ROLES, SCOPES, ApiKey, Org, User

#: what each user role may do; API keys carry their scopes directly
ROLE_PERMISSIONS = {
    "viewer": {"read"},
    "engineer": {"read", "upload", "reprocess", "acknowledge"},
    "admin": {"read", "upload", "reprocess", "acknowledge", "admin", "metrics"},
}
#: what each API-key scope allows (``upload`` covers re-running a tail's analyses)
SCOPE_PERMISSIONS = {
    "read": {"read"},
    "upload": {"upload", "reprocess"},
    "metrics": {"metrics"},
}


@dataclass(frozen=True)
class Principal:
    """Who is calling: one organisation, and what they may do there."""

    org_id: str
    kind: str  # "key" | "user"
    id: str
    name: str
    permissions: frozenset[str] = field(default_factory=frozenset)

    def can(self, permission: str) -> bool:
        return permission in self.permissions


def create_org(session: Session, *, name: str) -> Org:
    if not name.strip():
        raise InvalidInput("organisation name must not be empty")
    if session.scalar(select(Org).where(Org.name == name)) is not None:
        raise Conflict(f"organisation {name!r} exists")
    org = Org(name=name)
    session.add(org)
    session.flush()
    return org


def get_org(session: Session, *, name_or_id: str) -> Org:
    org = session.scalar(select(Org).where((Org.name == name_or_id) | (Org.id == name_or_id)))
    if org is None:
        raise NotFound(f"no organisation {name_or_id!r}")
    return org


def create_user(session: Session, *, org: Org, username: str, password: str, role: str) -> User:
    if role not in ROLES:
        raise InvalidInput(f"role must be one of {', '.join(ROLES)}; got {role!r}")
    if not username.strip():
        raise InvalidInput("username must not be empty")
    if len(password) < 8:
        raise InvalidInput("password must have at least 8 characters")
    if session.scalar(select(User).where(User.username == username)) is not None:
        raise Conflict(f"user {username!r} exists")
    user = User(
        org_id=org.id, username=username, password_hash=security.hash_password(password), role=role
    )
    session.add(user)
    session.flush()
    return user


def authenticate_user(session: Session, *, username: str, password: str) -> User | None:
    """The active user with this name and password, or None (same cost either way)."""
    user = session.scalar(select(User).where(User.username == username))
    return user if password_ok(user, password) else None


def password_ok(user: User | None, password: str) -> bool:
    """Whether ``password`` is the (active) user's; argon2 work even when there is no user.

    Pure computation on the loaded row: callers run it outside any database transaction.
    """
    if user is None:
        security.verify_password(_dummy_hash(), password)  # same cost whether or not it exists
        return False
    return bool(user.active and security.verify_password(user.password_hash, password))


@lru_cache(maxsize=1)
def _dummy_hash() -> str:
    return security.hash_password("not-a-real-password")


def create_api_key(
    session: Session, *, org: Org, name: str, scopes: list[str]
) -> tuple[ApiKey, str]:
    """A new key for ``org``; returns the row and the key itself (shown once, never stored)."""
    bad = [s for s in scopes if s not in SCOPES]
    if bad or not scopes:
        raise InvalidInput(
            f"scopes must be a non-empty subset of {', '.join(SCOPES)}; got {scopes}"
        )
    key, prefix, digest = security.generate_api_key()
    row = ApiKey(org_id=org.id, name=name, prefix=prefix, key_hash=digest, scopes=sorted(scopes))
    session.add(row)
    session.flush()
    return row, key


def revoke_api_key(session: Session, *, key_id: str) -> ApiKey:
    row = session.get(ApiKey, key_id)
    if row is None:
        raise NotFound(f"no API key {key_id!r}")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
        session.flush()
    return row


def list_api_keys(session: Session, *, org: Org | None = None) -> list[ApiKey]:
    q = select(ApiKey).order_by(ApiKey.created_at)
    if org is not None:
        q = q.where(ApiKey.org_id == org.id)
    return list(session.scalars(q))


def authenticate_key(session: Session, *, key: str) -> Principal | None:
    """The principal of a valid, unrevoked key, or None."""
    prefix = security.parse_api_key(key)
    if prefix is None:
        return None
    row = session.scalar(select(ApiKey).where(ApiKey.prefix == prefix))
    if row is None or row.revoked_at is not None or not security.key_matches(key, row.key_hash):
        return None
    perms: set[str] = set()
    for s in row.scopes:
        perms |= SCOPE_PERMISSIONS.get(s, set())
    return Principal(row.org_id, "key", row.id, row.name, frozenset(perms))


def user_principal(user: User) -> Principal:
    return Principal(
        user.org_id, "user", user.id, user.username, frozenset(ROLE_PERMISSIONS[user.role])
    )
