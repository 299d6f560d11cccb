"""The error every decoder and encoder of the transport capability raises."""

from __future__ import annotations

from thermokit._errors import InvalidInputError

#: Why a message was refused (:attr:`MessageError.reason`), for counting rejected messages.
REASONS: tuple[str, ...] = ("too_large", "malformed", "schema_version", "no_payload", "invalid")


class MessageError(InvalidInputError):
    """A message is not a valid node-protocol message (or cannot be encoded as one).

    Parameters
    ----------
    message : str
        What is wrong and what to do.
    reason : {"too_large", "malformed", "schema_version", "no_payload", "invalid"}
        Machine-readable cause, so that a receiver can count rejections by kind:
        over the size limit; not parseable (truncated, corrupt, not protobuf); a schema
        version this code does not know; an envelope without a payload; a field out of range
        (negative, NaN, unknown enum value, missing, too long).
    """

    def __init__(self, message: str, *, reason: str = "invalid") -> None:
        super().__init__(message)
        self.reason = reason
