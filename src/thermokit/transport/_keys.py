"""CurveZMQ key pairs of nodes and centrals, and the central's allow-list folder.

A key pair is two files in ZeroMQ's certificate format (``zmq.auth``): ``NAME.key`` (the
public key: safe to copy) and ``NAME.key_secret`` (public + secret key: stays on the machine
that owns it, mode 0600). A node's ``NAME`` is its ``node_id``: the central's allow-list
folder holds one ``NODE_ID.key`` per node it accepts, and the link takes a message's
identity from the key the handshake proved, i.e. from that file name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.transport._validate import NODE_ID_PATTERN


@dataclass(frozen=True)
class KeyPair:
    """A CurveZMQ key pair as loaded from its files.

    Attributes
    ----------
    name : str
        The pair's name (its files' stem): a node's ``node_id``, or e.g. ``"central"``.
    public : bytes
        Z85-encoded public key, 40 bytes.
    secret : bytes or None
        Z85-encoded secret key, 40 bytes; None when only the public file was loaded.
    """

    name: str
    public: bytes
    secret: bytes | None = None


def check_key_name(name: str) -> str:
    """Check a key pair's name: the ``node_id`` rule (1-64 of ``[A-Za-z0-9._-]``)."""
    if not isinstance(name, str) or NODE_ID_PATTERN.fullmatch(name) is None:
        raise InvalidInputError(
            f"a key name must be 1-64 characters of letters, digits, '.', '_' or '-', "
            f"starting with a letter or digit (it becomes the node_id), got {name!r}"
        )
    return name


def new_keypair(name: str, folder: str | os.PathLike[str], *, overwrite: bool = False) -> KeyPair:
    """Create ``folder/NAME.key`` and ``folder/NAME.key_secret`` (mode 0600).

    Parameters
    ----------
    name : str
        The pair's name; for a node, its ``node_id``.
    folder : path
        Where to write the two files (created if missing).
    overwrite : bool
        Replace an existing pair of that name (default: refuse).

    Returns
    -------
    KeyPair
        The new keys.

    Raises
    ------
    InvalidInputError
        ``name`` is not a valid node id.
    ThermokitIOError
        The pair exists and ``overwrite`` is false, or the folder is not writable.
    """
    import zmq.auth

    check_key_name(name)
    folder = Path(folder)
    public_file, secret_file = folder / f"{name}.key", folder / f"{name}.key_secret"
    if not overwrite and (public_file.exists() or secret_file.exists()):
        raise ThermokitIOError(
            f"a key pair named {name!r} exists in {folder}: choose another name or pass "
            "--overwrite (nodes holding the old key can no longer connect)"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        zmq.auth.create_certificates(folder, name, metadata={"name": name})
        secret_file.chmod(0o600)
    except OSError as exc:
        raise ThermokitIOError(f"cannot write a key pair into {folder}: {exc}") from exc
    return load_keypair(secret_file)


def load_keypair(path: str | os.PathLike[str]) -> KeyPair:
    """Load ``NAME.key`` (public only) or ``NAME.key_secret`` (both keys).

    Raises
    ------
    ThermokitIOError
        The file is missing or not a ZeroMQ certificate.
    """
    import zmq.auth

    path = Path(path)
    name = path.name.removesuffix(".key_secret").removesuffix(".key")
    try:
        public, secret = zmq.auth.load_certificate(path)
    except (OSError, ValueError) as exc:
        raise ThermokitIOError(
            f"cannot read the key file {path}: {exc}; make one with 'thermokit keys new'"
        ) from exc
    if path.name.endswith(".key_secret") and not secret:
        raise ThermokitIOError(f"{path} holds no secret key: pass the NAME.key_secret file")
    return KeyPair(name=name, public=public, secret=secret or None)


def load_allow_list(folder: str | os.PathLike[str]) -> dict[bytes, str]:
    """Read an allow-list folder: Z85 public key → node id (the ``NODE_ID.key`` file names).

    Raises
    ------
    ThermokitIOError
        The folder is missing, a file is unreadable, or two files hold the same key.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ThermokitIOError(
            f"the allow-list folder {folder} does not exist: create it and copy each node's "
            "NODE_ID.key there ('thermokit keys new NODE_ID' makes one)"
        )
    out: dict[bytes, str] = {}
    for path in sorted(folder.glob("*.key")):
        pair = load_keypair(path)
        if NODE_ID_PATTERN.fullmatch(pair.name) is None:
            raise ThermokitIOError(f"{path}: the file name is not a valid node id")
        if pair.public in out:
            raise ThermokitIOError(
                f"{path} and {out[pair.public]}.key hold the same public key: one node id "
                "per key; remove one of them"
            )
        out[pair.public] = pair.name
    return out
