"""A durable outbox: records that must reach Postgres, kept on local disk until they have.

A caller that must not lose a row when the database is away (an audit row, an e-stop, a run's
result) submits a typed ``Record``.  ``Outbox.submit`` appends it to the process's spool file
(``<data_dir>/outbox/<name>.spool``, one JSON line, fsync'd) and returns: it never waits on the
database, only on the disk (about 4 ms on the project's machine, so call it from a thread, not
on the event loop).  A background thread applies the records to Postgres in the order they were
submitted, one transaction each, retrying with exponential back-off (tenacity) while the
database is unreachable, and marks a record done in the spool only after its transaction has
committed.  After a crash of the process the spool is read again at start-up and whatever was
not marked done is applied again: every record carries a unique key and its ``apply`` must be
idempotent by that key (a unique column, ``INSERT ... ON CONFLICT``), so a record applied just
before the crash does not create a second row.

A record that fails for a reason other than the database being unreachable (a bug, a row that
cannot exist) would block every later record if retried forever: it is moved to
``<name>.rejected`` with its error, logged, and counted in ``state().rejected`` — kept, never
silently dropped.

The spool is bounded (``max_bytes`` of records waiting): past it ``submit`` raises
``OutboxFull`` rather than fill the disk during a long outage.

One spool per process: its ``<name>.lock`` is held (flock) while the outbox is open, so a second
process of the same name (two workers) takes ``<name>-2``, and so on.  A process that died
released its lock: the next one of that name replays its spool.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal, Self

import msgspec
import psycopg
import tenacity
from sqlalchemy import exc as sa_exc
from sqlalchemy.orm import Session

from db.session import session_scope

log = logging.getLogger(__name__)

DEFAULT_MAX_BYTES = 64 * 1024 * 1024
# Done-markers pile up in the spool while some record is still waiting; past this many bytes
# (and twice what is waiting) the file is rewritten with the waiting records only.
_COMPACT_BYTES = 4 * 1024 * 1024
_MAX_SLOTS = 16
# The errors that mean "the database is not there (yet)": retried.  Anything else is a fault
# of the record or the code, and retrying would block every later record.
_TRANSIENT: tuple[type[BaseException], ...] = (
    sa_exc.OperationalError,
    sa_exc.InterfaceError,
    sa_exc.DisconnectionError,
    sa_exc.TimeoutError,
    psycopg.OperationalError,
)


def new_key() -> str:
    """A record's unique key: 32 hex characters."""
    return uuid.uuid4().hex


class Record(msgspec.Struct, frozen=True, kw_only=True):
    """A row (or one transaction's worth of rows) that must reach Postgres.

    Subclasses set ``kind`` (its name in the spool, stable across releases) and implement
    ``apply``, which writes the record in the given session (the outbox commits) and must be
    idempotent by ``key``: applying it twice leaves the database as applying it once.
    """

    kind: ClassVar[str]
    key: str = msgspec.field(default_factory=new_key)

    def apply(self, session: Session) -> None:
        raise NotImplementedError


class OutboxFull(RuntimeError):
    """The spool holds ``max_bytes`` of records waiting for the database: nothing more fits."""


@dataclass(frozen=True)
class OutboxState:
    """What an operator needs to know about the outbox, for the field view."""

    pending: int
    """Records waiting for the database."""
    oldest_age_s: float | None
    """How long the oldest of them has waited (s); None when nothing waits."""
    last_error: str | None
    """The error of the latest failed attempt; None once an attempt has succeeded."""
    rejected: int
    """Records that failed for another reason than the database being away (see the module)."""
    spool: Path

    def describe(self) -> str | None:
        """One line for the operator, or None when nothing waits and nothing was rejected."""
        parts = []
        if self.pending:
            waited = f", oldest {self.oldest_age_s:.0f} s" if self.oldest_age_s else ""
            noun = "record" if self.pending == 1 else "records"
            parts.append(f"{self.pending} {noun} waiting for the database{waited}")
            if self.last_error:
                parts.append(f"last error: {self.last_error}")
        if self.rejected:
            parts.append(
                f"{self.rejected} rejected (kept in {self.spool.with_suffix('.rejected')})"
            )
        return "; ".join(parts) or None


class _Line(msgspec.Struct, frozen=True):
    """One line of the spool: a record put in, or one marked done (committed)."""

    op: Literal["put", "done"]
    key: str
    kind: str = ""
    at: float = 0.0
    """When it was submitted (unix s)."""
    record: msgspec.Raw = msgspec.Raw(b"null")


@dataclass
class _Pending:
    record: Record
    at: float
    size: int


def _enc_hook(value: object) -> object:
    """What msgspec does not encode itself: numpy's scalars and arrays (a run's result is
    computed with numpy; ``numpy.float64`` is a ``float`` to ``json`` but not to msgspec)."""
    if isinstance(value, float):
        return float(value)
    if isinstance(value, int):
        return int(value)
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return tolist()
    raise NotImplementedError(f"cannot keep a {type(value).__name__} in an outbox record")


_encoder = msgspec.json.Encoder(enc_hook=_enc_hook)
_line_decoder = msgspec.json.Decoder(_Line)


class Outbox:
    """The process's outbox.  ``with Outbox(...) as outbox:`` opens the spool, replays what it
    holds and starts applying; leaving it stops the thread (what is left stays in the spool)."""

    def __init__(
        self,
        *,
        database_url: str,
        directory: Path,
        name: str,
        kinds: Sequence[type[Record]],
        max_bytes: int = DEFAULT_MAX_BYTES,
        max_wait_s: float = 5.0,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.database_url = database_url
        self.max_bytes = max_bytes
        self._clock = clock
        self._decoders = {k.kind: msgspec.json.Decoder(k) for k in kinds}
        if len(self._decoders) != len(kinds):
            raise ValueError(f"two record kinds share a name: {[k.kind for k in kinds]}")
        directory.mkdir(parents=True, exist_ok=True)
        self._lock_fd, self.spool = _lock_slot(directory, name)
        self._rejected_path = self.spool.with_suffix(".rejected")
        self._cond = threading.Condition()
        self._pending: OrderedDict[str, _Pending] = OrderedDict()
        self._pending_bytes = 0
        self._rejected = _count_lines(self._rejected_path)
        self._last_error: str | None = None
        self._stopping = threading.Event()
        self._closed = False
        self._thread: threading.Thread | None = None
        irregular = self._load()
        self._fd = os.open(self.spool, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o600)
        self._file_bytes = os.fstat(self._fd).st_size
        if irregular:
            # A torn last line would run into the next record appended; lines kept aside would
            # be kept aside again at every start: rewrite the spool with what waits.
            self._compact()
        self._retrying = tenacity.Retrying(
            retry=tenacity.retry_if_exception_type(_TRANSIENT),
            wait=tenacity.wait_exponential_jitter(multiplier=0.1, max=max_wait_s, jitter=0.1),
            stop=lambda _state: self._stopping.is_set(),
            sleep=self._sleep,
            before_sleep=self._note_failure,
            reraise=True,
        )
        if self._pending:
            log.warning(
                "outbox %s: %d records from before a restart", self.spool, len(self._pending)
            )

    # -- the caller's side ------------------------------------------------------------------
    def submit(self, record: Record) -> str:
        """Spool ``record`` (written and fsync'd) and return its key; applied to Postgres later.

        Never waits on the database.  Raises ``OutboxFull`` when ``max_bytes`` of records are
        already waiting, ``ValueError`` for a record of a kind this outbox was not given.
        """
        if record.kind not in self._decoders:
            raise ValueError(f"outbox {self.spool}: no record kind {record.kind!r}")
        at = self._clock()
        raw = _encoder.encode(record)
        # What is applied is what a replay would apply: the record as the spool keeps it (plain
        # numbers for numpy's, say), not the caller's object.
        record = self._decoders[record.kind].decode(raw)
        line = _encoder.encode(_Line("put", record.key, record.kind, at, msgspec.Raw(raw)))
        line += b"\n"
        with self._cond:
            if self._closed:
                raise RuntimeError(f"outbox {self.spool} is closed")
            if record.key in self._pending:
                return record.key  # already waiting: the one row it will become is enough
            if self._pending_bytes + len(line) > self.max_bytes:
                raise OutboxFull(
                    f"outbox {self.spool} is full: {len(self._pending)} records "
                    f"({self._pending_bytes / 2**20:.1f} MiB) waiting for the database, the "
                    f"oldest for {at - next(iter(self._pending.values())).at:.0f} s; "
                    f"last error: {self._last_error}"
                )
            _write_all(self._fd, line)
            os.fsync(self._fd)
            self._file_bytes += len(line)
            self._pending[record.key] = _Pending(record, at, len(line))
            self._pending_bytes += len(line)
            self._cond.notify_all()
        return record.key

    def wait_applied(self, key: str, timeout_s: float) -> bool:
        """Whether the record ``key`` has left the spool (committed or rejected) within
        ``timeout_s``."""
        with self._cond:
            return self._cond.wait_for(lambda: key not in self._pending, timeout_s)

    def flush(self, timeout_s: float) -> bool:
        """Whether every record waiting now and since has been applied within ``timeout_s``."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._pending, timeout_s)

    def state(self) -> OutboxState:
        with self._cond:
            oldest = next(iter(self._pending.values()), None)
            return OutboxState(
                pending=len(self._pending),
                oldest_age_s=None if oldest is None else max(0.0, self._clock() - oldest.at),
                last_error=self._last_error,
                rejected=self._rejected,
                spool=self.spool,
            )

    # -- life cycle -------------------------------------------------------------------------
    def start(self, *, daemon: bool = False) -> None:
        """Start applying.  ``daemon``: for an outbox never closed, whose process may exit with
        it running; an exit in the middle of a transaction leaves the record to be applied again
        by the next process of this name."""
        self._thread = threading.Thread(
            target=self._run, name=f"outbox-{self.spool.stem}", daemon=daemon
        )
        self._thread.start()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop applying (after the record in hand, if the database answers) and release the
        spool; whatever is still waiting is applied by the next process of this name."""
        self._stopping.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout_s)
        with self._cond:
            # A thread still in a transaction after the timeout writes nothing more here: its
            # record stays spooled and is applied again (harmlessly) by the next process.
            self._closed = True
            os.close(self._fd)
            left = len(self._pending)
        os.close(self._lock_fd)  # releases the flock
        if left:
            log.warning("outbox %s closed with %d records still waiting", self.spool, left)

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the applier ------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stopping.is_set():
            with self._cond:
                self._cond.wait_for(lambda: self._pending or self._stopping.is_set())
                if self._stopping.is_set():
                    return
                key, item = next(iter(self._pending.items()))
            try:
                self._retrying(self._apply, item.record)
            except _TRANSIENT:
                return  # stopping while the database is away: the record stays spooled
            except Exception as exc:
                log.exception("outbox %s: %s %s rejected", self.spool, item.record.kind, key)
                self._reject(key, item, exc)
            else:
                self._done(key)

    def _sleep(self, seconds: float) -> None:
        """The back-off's wait, cut short by ``close``."""
        self._stopping.wait(seconds)

    def _apply(self, record: Record) -> None:
        with session_scope(self.database_url) as session:
            record.apply(session)
        if self._last_error is not None:
            log.warning("outbox %s: the database answers again", self.spool)
        self._last_error = None

    def _note_failure(self, state: tenacity.RetryCallState) -> None:
        error = state.outcome.exception() if state.outcome else None
        first = str(error).strip().splitlines()[0] if error and str(error).strip() else repr(error)
        if self._last_error is None:
            log.error("outbox %s: database unreachable, records wait: %s", self.spool, first)
        self._last_error = first

    def _done(self, key: str) -> None:
        with self._cond:
            if self._closed:
                return
            self._forget(key)
            if not self._pending:
                # Nothing waits: start the file afresh.  Not fsync'd: were the truncation
                # lost, the records would be applied again, which their keys make harmless.
                os.ftruncate(self._fd, 0)
                self._file_bytes = 0
            else:
                line = _encoder.encode(_Line("done", key)) + b"\n"
                _write_all(self._fd, line)
                self._file_bytes += len(line)
                if self._file_bytes > max(_COMPACT_BYTES, 2 * self._pending_bytes):
                    self._compact()
            self._cond.notify_all()

    def _reject(self, key: str, item: _Pending, error: Exception) -> None:
        entry = {
            "kind": item.record.kind,
            "key": key,
            "at": item.at,
            "error": f"{type(error).__name__}: {error}",
            "record": msgspec.to_builtins(item.record),
        }
        with open(self._rejected_path, "ab") as out:
            out.write(_encoder.encode(entry) + b"\n")
            out.flush()
            os.fsync(out.fileno())
        with self._cond:
            self._rejected += 1
        self._done(key)

    def _forget(self, key: str) -> None:
        item = self._pending.pop(key, None)
        if item is not None:
            self._pending_bytes -= item.size

    def _compact(self) -> None:
        """Rewrite the spool with the waiting records only (atomically: write, fsync, rename)."""
        tmp = self.spool.with_suffix(".tmp")
        with open(tmp, "wb") as out:
            for key, item in self._pending.items():
                raw = msgspec.Raw(_encoder.encode(item.record))
                out.write(_encoder.encode(_Line("put", key, item.record.kind, item.at, raw)))
                out.write(b"\n")
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, self.spool)
        _fsync_dir(self.spool.parent)
        os.close(self._fd)
        self._fd = os.open(self.spool, os.O_WRONLY | os.O_APPEND)
        self._file_bytes = os.fstat(self._fd).st_size

    def _load(self) -> bool:
        """What the spool holds from a process that died: every record put and not done.
        Whether anything in it was torn or unreadable."""
        if not self.spool.exists():
            return False
        content = self.spool.read_bytes()
        irregular = bool(content) and not content.endswith(b"\n")
        lines = content.split(b"\n")
        for number, raw in enumerate(lines, 1):
            if not raw.strip():
                continue
            try:
                line = _line_decoder.decode(raw)
            except msgspec.DecodeError:
                # Only a write cut short by the crash can be torn, and its submit never
                # returned: its caller was not told it was kept.
                log.warning("outbox %s: line %d is incomplete, skipped", self.spool, number)
                irregular = True
                continue
            if line.op == "done":
                self._forget(line.key)
                continue
            decoder = self._decoders.get(line.kind)
            if decoder is None:
                self._keep_unreadable(line, f"no record kind {line.kind!r} in this release")
                irregular = True
                continue
            try:
                record = decoder.decode(line.record)
            except msgspec.DecodeError as exc:
                self._keep_unreadable(line, str(exc))
                irregular = True
                continue
            size = len(raw) + 1
            self._pending[line.key] = _Pending(record, line.at, size)
            self._pending_bytes += size
        return irregular

    def _keep_unreadable(self, line: _Line, why: str) -> None:
        log.error(
            "outbox %s: %s %s cannot be read (%s): kept aside", self.spool, line.kind, line.key, why
        )
        entry = {"kind": line.kind, "key": line.key, "at": line.at, "error": why}
        with open(self._rejected_path, "ab") as out:
            out.write(_encoder.encode(entry)[:-1] + b',"record":' + bytes(line.record) + b"}\n")
            out.flush()
            os.fsync(out.fileno())
        self._rejected += 1


def _lock_slot(directory: Path, name: str) -> tuple[int, Path]:
    """The first spool of ``name`` no live process holds: (the held lock's fd, its path)."""
    for slot in range(1, _MAX_SLOTS + 1):
        stem = name if slot == 1 else f"{name}-{slot}"
        fd = os.open(directory / f"{stem}.lock", os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return fd, directory / f"{stem}.spool"
    raise RuntimeError(
        f"{_MAX_SLOTS} processes named {name!r} already hold outboxes in {directory}"
    )


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _count_lines(path: Path) -> int:
    with contextlib.suppress(FileNotFoundError):
        return path.read_bytes().count(b"\n")
    return 0
