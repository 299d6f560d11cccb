"""Operators file and login sessions."""

from __future__ import annotations

import pytest

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.apps.central import Sessions, add_user, hash_password, read_users
from thermokit.apps.central._auth import verify_password


def test_hash_and_verify():
    h = hash_password("correct horse")
    assert verify_password("correct horse", h)
    assert not verify_password("wrong horse", h)
    assert not verify_password("x", "garbage")
    assert hash_password("same") != hash_password("same")  # salted


def test_users_file(tmp_path):
    path = tmp_path / "operators"
    add_user(path, "alice", "secret-one")
    add_user(path, "bob", "secret-two")
    add_user(path, "alice", "secret-three")
    users = read_users(path)
    assert sorted(users) == ["alice", "bob"]
    assert verify_password("secret-three", users["alice"])
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    with pytest.raises(InvalidInputError, match="at least 8"):
        add_user(path, "carol", "short")
    with pytest.raises(InvalidInputError, match="no ':'"):
        add_user(path, "a:b", "long enough")
    with pytest.raises(ThermokitIOError, match="add-operator"):
        read_users(tmp_path / "missing")
    (tmp_path / "bad").write_text("no separator here\n")
    with pytest.raises(ThermokitIOError, match="NAME:HASH"):
        read_users(tmp_path / "bad")


def test_sessions_expire_and_log_out():
    s = Sessions({"alice": hash_password("secret-one")}, lifetime_s=0.2)
    assert s.login("alice", "nope") is None and s.login("mallory", "secret-one") is None
    token = s.login("alice", "secret-one")
    assert token and s.user(token) == "alice"
    s.logout(token)
    assert s.user(token) is None
    import time

    token = s.login("alice", "secret-one")
    time.sleep(0.3)
    assert s.user(token) is None
