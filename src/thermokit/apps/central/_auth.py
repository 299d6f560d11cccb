"""Operators of the central: a users file of PBKDF2 password hashes, and login sessions."""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import threading
import time
from pathlib import Path

from thermokit._errors import InvalidInputError, ThermokitIOError

_ITERATIONS = 200_000


def hash_password(password: str, *, salt: bytes | None = None) -> str:
    """``pbkdf2_sha256$ITERATIONS$SALT_HEX$HASH_HEX`` of a password."""
    salt = os.urandom(16) if salt is None else salt
    digest = hashlib.pbkdf2_hmac("sha256", password.encode(), salt, _ITERATIONS)
    return f"pbkdf2_sha256${_ITERATIONS}${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str) -> bool:
    """True when ``password`` matches a :func:`hash_password` string (constant time)."""
    try:
        algo, iterations, salt, digest = stored.split("$")
    except ValueError:
        return False
    if algo != "pbkdf2_sha256":
        return False
    got = hashlib.pbkdf2_hmac("sha256", password.encode(), bytes.fromhex(salt), int(iterations))
    return hmac.compare_digest(got.hex(), digest)


def read_users(path: str | os.PathLike[str]) -> dict[str, str]:
    """Read a users file: one ``NAME:HASH`` per line (``#`` comments)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ThermokitIOError(
            f"cannot read the operators file {path}: {exc}; create one with "
            "'thermokit central add-operator NAME --users FILE'"
        ) from exc
    users = {}
    for n, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, stored = line.partition(":")
        if not sep or not name:
            raise ThermokitIOError(f"{path}:{n}: expected NAME:HASH, got {line[:40]!r}")
        users[name] = stored
    return users


def add_user(path: str | os.PathLike[str], name: str, password: str) -> None:
    """Add or replace one operator in a users file (created mode 0600)."""
    if not name or ":" in name or name.strip() != name:
        raise InvalidInputError(f"an operator name has no ':' or spaces around it, got {name!r}")
    if len(password) < 8:
        raise InvalidInputError("an operator password must have at least 8 characters")
    path = Path(path)
    users = read_users(path) if path.exists() else {}
    users[name] = hash_password(password)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{u}:{h}\n" for u, h in users.items()), encoding="utf-8")
    path.chmod(0o600)


class Sessions:
    """Login sessions: random bearer tokens with an expiry, held in memory.

    Parameters
    ----------
    users : dict
        Operator name → password hash (:func:`read_users`).
    lifetime_s : float
        How long a session lasts after login.
    """

    def __init__(self, users: dict[str, str], *, lifetime_s: float = 12 * 3600) -> None:
        self.users = users
        self.lifetime_s = lifetime_s
        self._tokens: dict[str, tuple[str, float]] = {}
        self._lock = threading.Lock()

    def login(self, name: str, password: str) -> str | None:
        """A new session token, or None for a wrong name or password."""
        stored = self.users.get(name)
        # Hash even for an unknown name, so that timing does not tell which names exist.
        ok = verify_password(password, stored or hash_password("", salt=b"0" * 16))
        if stored is None or not ok:
            return None
        token = secrets.token_urlsafe(32)
        with self._lock:
            self._tokens[token] = (name, time.monotonic() + self.lifetime_s)
        return token

    def user(self, token: str | None) -> str | None:
        """The operator of a valid, unexpired token, else None."""
        if not token:
            return None
        with self._lock:
            entry = self._tokens.get(token)
            if entry is None:
                return None
            if entry[1] < time.monotonic():
                del self._tokens[token]
                return None
            return entry[0]

    def logout(self, token: str) -> None:
        """End a session."""
        with self._lock:
            self._tokens.pop(token, None)
