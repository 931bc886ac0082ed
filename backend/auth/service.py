"""Accounts: users, roles and passwords, logins, and the check of a token against its account.

Every change that should end a user's sessions (role, password, deactivation) bumps
``users.token_version``; a token carries the version it was issued at and is refused once they
differ (:func:`check_claims`).  Functions here open their own short sessions: no database
connection is held while a password is hashed, and the in-process :class:`KnownAccounts` is told
of a change only once it is committed.  The CLI calls the same functions.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

from sqlalchemy import func, select
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.auth import passwords
from backend.auth.schemas import TokenResponse
from backend.auth.throttle import LoginThrottle
from backend.auth.tokens import (
    ROLE_RANK,
    ROLES,
    Role,
    TokenClaims,
    decode_token,
    issue_token,
    require_role,
)
from backend.errors import Conflict, Invalid, NotFound, Unauthorized
from config.settings import DEV_ADMIN_PASSWORD, Settings
from db.models import User
from db.session import session_scope

__all__ = [
    "ROLES",
    "ROLE_RANK",
    "Role",
    "decode_token",
    "require_role",
]

log = logging.getLogger(__name__)
WRONG = "unknown user or wrong password"


@dataclass(frozen=True)
class AccountState:
    """What a token is checked against: the account's role, active flag and token version."""

    username: str
    role: str
    active: bool
    version: int

    @classmethod
    def of(cls, user: User) -> AccountState:
        return cls(user.username, user.role, user.active, user.token_version)


class KnownAccounts:
    """The newest state of each account this process has seen, from the database or from its
    own committed changes.  The e-stop checks a token against it without the database
    (backend/deps.py, ``EstopCallerDep``): a change made elsewhere (the CLI) reaches it at the
    next request that reads the database's accounts (anyone's, :func:`check_token`)."""

    def __init__(self) -> None:
        self._states: dict[str, AccountState] = {}
        self._lock = threading.Lock()

    def saw(self, state: AccountState) -> None:
        with self._lock:
            old = self._states.get(state.username)
            # Versions only grow: a slow read must not bring back an older state.
            if old is None or state.version >= old.version:
                self._states[state.username] = state

    def get(self, username: str) -> AccountState | None:
        with self._lock:
            return self._states.get(username)


def check_claims(claims: TokenClaims, state: AccountState | None) -> None:
    """Refuse (401) a token whose account is gone, disabled, or changed since it was issued."""
    who = claims.username
    if state is None:
        raise Unauthorized(f"account {who} does not exist: log in again")
    if not state.active:
        raise Unauthorized(f"account {who} is disabled")
    if state.version != claims.version or state.role != claims.role:
        raise Unauthorized(
            f"this token predates a change to account {who} (role, password or "
            "deactivation): log in again"
        )


def account_state(database_url: str, username: str) -> AccountState | None:
    """The account as the database has it now (one indexed read)."""
    return account_states(database_url, username).get(username)


def account_states(database_url: str, username: str | None = None) -> dict[str, AccountState]:
    """Every account's state (a few rows on a test track), or only ``username``'s."""
    query = select(User.username, User.role, User.active, User.token_version)
    if username is not None:
        query = query.where(User.username == username)
    with session_scope(database_url) as session:
        rows = session.execute(query).all()
    return {r.username: AccountState(r.username, r.role, r.active, r.token_version) for r in rows}


async def check_token(
    token: str,
    *,
    secret: str,
    database_url: str,
    known: KnownAccounts,
    fall_back: bool = False,
) -> TokenClaims:
    """The claims of a token that is valid now: signature, expiry, and the account (database).
    With ``fall_back``, a database that cannot be read gives :func:`check_token_cached`'s
    answer instead of the error (the live stream must outlast a database outage).

    Every account's state is read, not only the caller's: so a change made from another
    process (the CLI) reaches the e-stop's check (:func:`check_token_cached`) at anyone's next
    request, not only at that account's.
    """
    claims = decode_token(token, secret=secret)
    try:
        states = await run_in_threadpool(account_states, database_url)
    except SQLAlchemyError:
        if not fall_back:
            raise
        log.warning("accounts unreadable: %s checked against the last known state", claims.username)
        return check_token_cached(token, secret=secret, known=known)
    for state in states.values():
        known.saw(state)
    check_claims(claims, states.get(claims.username))
    return claims


def check_token_cached(token: str, *, secret: str, known: KnownAccounts) -> TokenClaims:
    """The claims of a token with a valid signature and expiry whose account this process does
    not know to be disabled or changed.  No I/O: for the e-stop."""
    claims = decode_token(token, secret=secret)
    state = known.get(claims.username)
    if state is not None:
        check_claims(claims, state)
    return claims


# --- logins ---------------------------------------------------------------------------------


def _login_lookup(database_url: str, username: str) -> tuple[str, AccountState] | None:
    with session_scope(database_url) as session:
        user = session.scalar(select(User).where(User.username == username))
        return None if user is None else (user.password_hash, AccountState.of(user))


async def login(
    *,
    database_url: str,
    username: str,
    password: str,
    address: str | None,
    throttle: LoginThrottle,
    known: KnownAccounts,
    settings: Settings,
) -> TokenResponse:
    """A token for a correct password of an active account.

    Throttled (429) per account and address; an unknown name is checked against a dummy hash,
    so it costs as long as a known one and the answer is the same.
    """
    throttle.check(username=username, address=address)
    found = await run_in_threadpool(_login_lookup, database_url, username)
    matches = await passwords.verify(found[0] if found else None, password)
    if found is None or not matches or not found[1].active:
        throttle.failed(username=username, address=address)
        raise Unauthorized(WRONG)
    throttle.succeeded(username=username)
    state = found[1]
    known.saw(state)
    return _token_for(state, settings)


def _token_for(state: AccountState, settings: Settings) -> TokenResponse:
    token = issue_token(
        username=state.username,
        role=state.role,
        version=state.version,
        secret=settings.secret_key,
        ttl_s=settings.token_ttl_s,
    )
    return TokenResponse(access_token=token, username=state.username, role=state.role)


async def change_own_password(
    *,
    database_url: str,
    claims: TokenClaims,
    old_password: str,
    new_password: str,
    throttle: LoginThrottle,
    address: str | None,
    known: KnownAccounts,
    settings: Settings,
) -> TokenResponse:
    """Set the caller's password, given the old one; their other tokens end, a new one is
    returned.  The old password is throttled like a login (it is as good a guessing oracle)."""
    _check_policy(new_password)
    throttle.check(username=claims.username, address=address)
    found = await run_in_threadpool(_login_lookup, database_url, claims.username)
    if found is None or not await passwords.verify(found[0], old_password):
        throttle.failed(username=claims.username, address=address)
        raise Unauthorized("the old password is wrong")
    throttle.succeeded(username=claims.username)
    new_hash = await passwords.hash_password(new_password)
    user = await run_in_threadpool(
        _update, database_url, claims.username, known, password_hash=new_hash
    )
    return _token_for(AccountState.of(user), settings)


# --- managing accounts (admin API and CLI) ----------------------------------------------------


def _check_policy(password: str) -> None:
    try:
        passwords.check_policy(password)
    except ValueError as exc:
        raise Invalid(str(exc)) from None


def _check_role(role: str) -> Role:
    if role not in ROLE_RANK:
        raise Invalid(f"unknown role {role!r}: one of {', '.join(ROLES)}")
    return role  # type: ignore[return-value]


def _locked_user(session: Session, username: str) -> User:
    user = session.scalar(select(User).where(User.username == username).with_for_update())
    if user is None:
        raise NotFound(f"no user {username!r}")
    return user


def _keep_an_admin(session: Session, user: User, *, role: str, active: bool) -> None:
    """Refuse to demote or disable the last active admin: nobody could manage accounts then."""
    if user.role != "admin" or not user.active or (role == "admin" and active):
        return
    # Locks every active admin, so two admins demoting each other at once cannot both win.
    admins = session.scalars(
        select(User.id).where(User.role == "admin", User.active).with_for_update()
    ).all()
    if len(admins) <= 1:
        raise Conflict(
            f"{user.username} is the last active admin: make another admin first, "
            "or nobody can manage accounts"
        )


def _update(
    database_url: str,
    username: str,
    known: KnownAccounts | None,
    *,
    role: str | None = None,
    active: bool | None = None,
    password_hash: str | None = None,
) -> User:
    with session_scope(database_url) as session:
        user = _locked_user(session, username)
        new_role = user.role if role is None else _check_role(role)
        new_active = user.active if active is None else active
        _keep_an_admin(session, user, role=new_role, active=new_active)
        changed = new_role != user.role or new_active != user.active or password_hash is not None
        user.role, user.active = new_role, new_active
        if password_hash is not None:
            user.password_hash = password_hash
        if changed:
            user.token_version += 1
        session.flush()
    if known is not None:
        known.saw(AccountState.of(user))
    log.info("account %s: role %s, active %s, token version %s", *_summary(user))
    return user


def _summary(user: User) -> tuple[str, str, bool, int]:
    return user.username, user.role, user.active, user.token_version


def list_users(database_url: str) -> list[User]:
    with session_scope(database_url) as session:
        return list(session.scalars(select(User).order_by(User.username)))


def create_user(
    database_url: str,
    *,
    username: str,
    password: str,
    role: str,
    known: KnownAccounts | None = None,
) -> User:
    _check_policy(password)
    role = _check_role(role)
    password_hash = passwords.hash_blocking(password)
    with session_scope(database_url) as session:
        exists = session.scalar(
            select(func.count()).select_from(User).where(User.username == username)
        )
        if exists:
            raise Conflict(f"user {username!r} exists already")
        user = User(
            username=username,
            password_hash=password_hash,
            role=role,
            active=True,
            token_version=0,
            created_at=time.time(),
        )
        session.add(user)
        session.flush()
    if known is not None:
        known.saw(AccountState.of(user))
    log.info("account %s created with role %s", username, role)
    return user


def set_role(
    database_url: str, *, username: str, role: str, known: KnownAccounts | None = None
) -> User:
    return _update(database_url, username, known, role=role)


def set_active(
    database_url: str, *, username: str, active: bool, known: KnownAccounts | None = None
) -> User:
    return _update(database_url, username, known, active=active)


def set_password(
    database_url: str, *, username: str, password: str, known: KnownAccounts | None = None
) -> User:
    _check_policy(password)
    return _update(database_url, username, known, password_hash=passwords.hash_blocking(password))


# --- start-up ---------------------------------------------------------------------------------


class BootstrapRefused(RuntimeError):
    """The API must not start with these accounts (production with a development password)."""


def ensure_user(session: Session, *, username: str, password: str, role: Role) -> User:
    """Create the user if missing (the bootstrap admin, test fixtures); never overwrites."""
    user = session.scalar(select(User).where(User.username == username))
    if user is None:
        user = User(
            username=username,
            password_hash=passwords.hash_blocking(password),
            role=role,
            active=True,
            token_version=0,
            created_at=time.time(),
        )
        session.add(user)
        session.flush()
    return user


def bootstrap_accounts(session: Session, *, settings: Settings) -> None:
    """Create the first admin if missing; in production, refuse to start while any active
    account still has the development password (also on a database made in development,
    where ``TM_ADMIN_PASSWORD`` never reached the existing admin)."""
    ensure_user(
        session,
        username=settings.admin_username,
        password=settings.admin_password,
        role="admin",
    )
    if settings.env == "development":
        return
    active = session.scalars(select(User).where(User.active).order_by(User.username)).all()
    weak = [
        u.username for u in active if passwords.verify_blocking(u.password_hash, DEV_ADMIN_PASSWORD)
    ]
    if weak:
        names = ", ".join(weak)
        raise BootstrapRefused(
            f"TM_ENV={settings.env}: the account(s) {names} still have the development "
            f"password {DEV_ADMIN_PASSWORD!r}. Set a new one with "
            f"`troublemaker users passwd {weak[0]}` (or `troublemaker users disable "
            f"{weak[0]}`) against this database, then start again."
        )
