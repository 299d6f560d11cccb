"""The central's ack bookkeeping: which seqs of each node's boot epochs are accounted for."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass
class _Stream:
    contiguous: int = 0  # every seq in 1..contiguous is stored or declared lost
    above: set[int] = field(default_factory=set)  # stored seqs > contiguous
    lost: list[tuple[int, int]] = field(default_factory=list)  # declared-lost ranges

    def advance(self) -> None:
        while True:
            nxt = self.contiguous + 1
            if nxt in self.above:
                self.above.discard(nxt)
                self.contiguous = nxt
                continue
            hit = [r for r in self.lost if r[0] <= nxt <= r[1]]
            if not hit:
                break
            self.contiguous = max(r[1] for r in hit)
            self.lost = [r for r in self.lost if r[1] > self.contiguous]
            self.above = {s for s in self.above if s > self.contiguous}


class AckBook:
    """Per node and boot epoch: the seqs stored or declared lost, and the cumulative ack.

    The central asks :meth:`is_new` before storing a message (a duplicate is acknowledged
    again, never stored again), calls :meth:`mark_stored` / :meth:`mark_lost` once the
    transaction that stored it has committed, and sends :meth:`acks`.
    """

    def __init__(self) -> None:
        self._streams: dict[tuple[str, int], _Stream] = {}

    def _stream(self, node_id: str, boot_epoch: int) -> _Stream:
        key = (node_id, boot_epoch)
        st = self._streams.get(key)
        if st is None:
            st = self._streams[key] = _Stream()
        return st

    def is_new(self, node_id: str, boot_epoch: int, seq: int) -> bool:
        """True when ``seq`` of that epoch is neither stored nor below the cumulative ack."""
        st = self._streams.get((node_id, boot_epoch))
        if st is None:
            return True
        return seq > st.contiguous and seq not in st.above

    def mark_stored(self, node_id: str, boot_epoch: int, seqs: Iterable[int]) -> None:
        """Record committed seqs."""
        st = self._stream(node_id, boot_epoch)
        st.above.update(s for s in seqs if s > st.contiguous)
        st.advance()

    def mark_lost(self, node_id: str, boot_epoch: int, ranges: Iterable[tuple[int, int]]) -> None:
        """Record inclusive seq ranges a node declared lost (``DataLost``)."""
        st = self._stream(node_id, boot_epoch)
        st.lost.extend((a, b) for a, b in ranges if b > st.contiguous)
        st.advance()

    def set_contiguous(self, node_id: str, boot_epoch: int, seq: int) -> None:
        """Restore a persisted cumulative ack (at start-up)."""
        st = self._stream(node_id, boot_epoch)
        st.contiguous = max(st.contiguous, seq)
        st.above = {s for s in st.above if s > st.contiguous}
        st.advance()

    def contiguous(self, node_id: str, boot_epoch: int) -> int:
        """The cumulative ack of one stream (0 = nothing yet)."""
        st = self._streams.get((node_id, boot_epoch))
        return 0 if st is None else st.contiguous

    def acks(self, node_id: str, boot_epochs: Iterable[int]) -> dict[int, int]:
        """Boot epoch → cumulative ack for the given epochs of one node (those with one)."""
        out = {}
        for e in boot_epochs:
            c = self.contiguous(node_id, e)
            if c >= 1:
                out[e] = c
        return out
