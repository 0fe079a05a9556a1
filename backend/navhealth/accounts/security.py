"""Password hashing (argon2id), API-key generation and hashing, session and CSRF tokens."""

from __future__ import annotations

import hashlib
import hmac
import secrets

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

#: argon2id with the library's RFC 9106 "low memory" defaults (t=3, m=64 MiB, p=4)
_HASHER = PasswordHasher()

KEY_PREFIX = "nh"


def hash_password(password: str) -> str:
    """argon2id hash of ``password`` in the PHC string format."""
    if not password:
        raise ValueError("password must not be empty")
    return _HASHER.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return _HASHER.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def generate_api_key() -> tuple[str, str, str]:
    """A new key ``nh_<prefix>_<secret>``; returns ``(key, prefix, sha256 hex of key)``.

    The prefix (8 hex characters) finds the row; the secret carries 192 random bits, so a
    plain SHA-256 of the key is as safe as a slow hash and costs nothing per request.
    """
    prefix = secrets.token_hex(4)
    key = f"{KEY_PREFIX}_{prefix}_{secrets.token_urlsafe(24)}"
    return key, prefix, hash_api_key(key)


def hash_api_key(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def parse_api_key(key: str) -> str | None:
    """The prefix of a well-formed key, or None."""
    parts = key.split("_", 2)
    if len(parts) != 3 or parts[0] != KEY_PREFIX or len(parts[1]) != 8 or not parts[2]:
        return None
    return parts[1]


def key_matches(key: str, key_hash: str) -> bool:
    return hmac.compare_digest(hash_api_key(key), key_hash)


def csrf_token(secret_key: str, session_nonce: str) -> str:
    """The CSRF token bound to one session (HMAC of its nonce under the service secret)."""
    return hmac.new(secret_key.encode(), f"csrf:{session_nonce}".encode(), "sha256").hexdigest()
