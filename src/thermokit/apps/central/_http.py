"""The central's HTTP side (FastAPI): login, the JSON API, the operator dashboard, live SSE.

Every page and route but the login page (``GET /login``, its assets ``/static/login.js``
and ``/static/common.css``) and ``POST /api/login`` needs a session: the
``thermokit_session`` cookie the login sets (``HttpOnly``, ``SameSite=Strict``), or
``Authorization: Bearer TOKEN`` with the token it returns. Without one an API route
answers 401 and a page redirects to ``/login``. Requests that change something
(acknowledging, logging out) made with the cookie must also carry the session's CSRF token
in an ``X-CSRF-Token`` header (``GET /api/session`` gives it to the page). Wrong passwords
are rate-limited per user name and per client address (429 with ``Retry-After``).

No ``from __future__ import annotations`` here: FastAPI reads the route functions'
annotations at run time, and the names they use are imported inside :func:`make_app`.
"""

import asyncio
import json
import secrets
from typing import Any

from thermokit.apps.central._auth import Sessions
from thermokit.apps.central._dashboard import (
    PUBLIC_ASSETS,
    LoginLimiter,
    csrf_ok,
    csrf_token,
    load_assets,
)
from thermokit.apps.central._dashboard_live import LiveHub, sse_message
from thermokit.store import Store, StoreUnavailableError, UnknownEventError

COOKIE = "thermokit_session"
_JSON = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
CSRF_HEADER = "X-CSRF-Token"

_SECURITY_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        "connect-src 'self'; frame-ancestors 'none'; form-action 'self'"
    ),
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
}


def _csv(value: str | None) -> list[str] | None:
    return [v for v in value.split(",") if v] if value else None


def make_app(
    store: Store,
    sessions: Sessions,
    status: Any = None,
    *,
    hub: LiveHub | None = None,
    site: dict[str, Any] | None = None,
    limiter: LoginLimiter | None = None,
) -> Any:
    """Build the FastAPI application over a store.

    Parameters
    ----------
    store : Store
        Read here, and written for acknowledgements (the service's ingest loop stores).
    sessions : Sessions
        Operators and their sessions.
    status : callable, optional
        Returns a JSON-able dict of the service's counters (``GET /api/status``).
    hub : LiveHub, optional
        Where the ingest loop publishes after each commit; ``GET /api/stream`` relays it
        as Server-Sent Events. None = a hub nobody publishes to.
    site : dict, optional
        The site plan (:func:`~thermokit.apps.central._dashboard.load_site_plan`) the
        dashboard's map draws; None = the map shows only what the nodes send.
    limiter : LoginLimiter, optional
        Wrong-password limit (default: 5 per minute per user name and per address).
    """
    from fastapi import Body, Depends, FastAPI, HTTPException, Request, Response
    from fastapi.concurrency import run_in_threadpool
    from fastapi.responses import JSONResponse, RedirectResponse, StreamingResponse
    from pydantic import BaseModel

    app = FastAPI(title="thermokit central", docs_url=None, redoc_url=None, openapi_url=None)
    hub = hub if hub is not None else LiveHub()
    limiter = limiter if limiter is not None else LoginLimiter()
    assets = load_assets()
    secret = secrets.token_bytes(32)  # CSRF tokens: valid for this process's sessions only

    class Login(BaseModel):
        username: str
        password: str

    class Ack(BaseModel):
        note: str = ""

    def _token(request: Request) -> tuple[str | None, bool]:
        auth = request.headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip(), False
        return request.cookies.get(COOKIE), True

    def operator(request: Request) -> str:
        token, _ = _token(request)
        user = sessions.user(token)
        if user is None:
            raise HTTPException(
                status_code=401,
                detail="log in first: POST /api/login with username and password",
                headers={"WWW-Authenticate": "Bearer"},
            )
        return user

    def changing(request: Request, user: str = Depends(operator)) -> str:
        """An operator whose cookie-borne request also carries the session's CSRF token."""
        token, by_cookie = _token(request)
        if by_cookie and not csrf_ok(secret, token or "", request.headers.get(CSRF_HEADER)):
            raise HTTPException(
                status_code=403,
                detail=f"missing or wrong {CSRF_HEADER} header: reload the dashboard "
                "(GET /api/session gives the token)",
            )
        return user

    @app.middleware("http")
    async def _headers(request: Request, call_next: Any) -> Any:
        response = await call_next(request)
        for key, value in _SECURITY_HEADERS.items():
            response.headers.setdefault(key, value)
        return response

    @app.exception_handler(StoreUnavailableError)
    def _unavailable(_request: Request, exc: StoreUnavailableError) -> JSONResponse:
        return JSONResponse(status_code=503, content={"detail": str(exc)})

    def _json(body: Any) -> Response:
        return Response(_JSON.encode(body), media_type="application/json")

    def _asset(name: str) -> Response:
        content, media = assets[name]
        return Response(content, media_type=media, headers={"Cache-Control": "no-cache"})

    # -- pages -----------------------------------------------------------------------

    @app.get("/login", include_in_schema=False)
    def login_page() -> Response:
        return _asset("login.html")

    @app.get("/", include_in_schema=False)
    def dashboard_page(request: Request) -> Response:
        if sessions.user(_token(request)[0]) is None:
            return RedirectResponse("/login", status_code=303)
        return _asset("dashboard.html")

    @app.get("/static/{name}", include_in_schema=False)
    def static(name: str, request: Request) -> Response:
        if name not in assets:
            raise HTTPException(status_code=404, detail=f"no asset {name!r}")
        if name not in PUBLIC_ASSETS:
            operator(request)
        return _asset(name)

    # -- session ---------------------------------------------------------------------

    @app.post("/api/login")
    def login(body: Login, request: Request, response: Response) -> dict[str, str]:
        keys = (f"user:{body.username}", f"addr:{request.client.host if request.client else '-'}")
        wait = limiter.retry_after(*keys)
        if wait > 0:
            raise HTTPException(
                status_code=429,
                detail=f"too many wrong passwords for this user or address: wait "
                f"{int(wait) + 1} s and try again",
                headers={"Retry-After": str(int(wait) + 1)},
            )
        token = sessions.login(body.username, body.password)
        if token is None:
            limiter.failed(*keys)
            raise HTTPException(status_code=401, detail="wrong user name or password")
        response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return {"token": token, "username": body.username}

    @app.post("/api/logout")
    def logout(request: Request, response: Response, user: str = Depends(changing)) -> dict:
        token, _ = _token(request)
        sessions.logout((token or "").strip())
        response.delete_cookie(COOKIE)
        return {"logged_out": user}

    @app.get("/api/session")
    def session(request: Request, user: str = Depends(operator)) -> dict[str, str]:
        token, _ = _token(request)
        return {"username": user, "csrf_token": csrf_token(secret, token or "")}

    # -- the JSON API ----------------------------------------------------------------

    @app.get("/api/events")
    def events(
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        node_id: str | None = None,
        kind: str | None = None,
        after_id: int | None = None,
        limit: int = 1000,
        _user: str = Depends(operator),
    ) -> Response:
        if not 1 <= limit <= 100_000:
            raise HTTPException(status_code=422, detail="limit must be 1..100000")
        return _json(store.events(
            since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, node_id=node_id,
            kind=_csv(kind), after_id=after_id, limit=limit,
        ))  # fmt: skip

    @app.get("/api/dashboard/events")
    def event_page(
        node_id: str | None = None,
        kind: str | None = None,
        object_class: str | None = None,
        rule: str | None = None,
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        acknowledged: bool | None = None,
        before_id: int | None = None,
        after_id: int | None = None,
        limit: int = 100,
        total: bool = True,
        _user: str = Depends(operator),
    ) -> Response:
        if not 1 <= limit <= 1000:
            raise HTTPException(status_code=422, detail="limit must be 1..1000 (a page)")
        filters: dict[str, Any] = dict(
            node_id=_csv(node_id), kind=_csv(kind), object_class=_csv(object_class),
            rule=_csv(rule), since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns,
            acknowledged=acknowledged,
        )  # fmt: skip
        rows = store.event_page(**filters, before_id=before_id, after_id=after_id, limit=limit)
        body = {
            "events": rows,
            "total": store.count_events(**filters) if total else None,
            "next_before_id": rows[-1]["id"] if len(rows) == limit else None,
        }
        # Plain JSON of plain rows: FastAPI's response validation cost 10× the query.
        return _json(body)

    @app.get("/api/dashboard/facets")
    def facets(_user: str = Depends(operator)) -> dict[str, list[str]]:
        return store.event_facets()

    @app.post("/api/events/{event_id}/ack")
    def acknowledge(
        event_id: int, body: Ack = Body(default_factory=Ack), user: str = Depends(changing)
    ) -> dict[str, Any]:
        try:
            ack = store.acknowledge(event_id, user, note=body.note)
        except UnknownEventError as exc:
            raise HTTPException(status_code=404, detail=str(exc)) from exc
        hub.publish("ack", {k: v for k, v in ack.items() if k != "new"})
        return ack

    @app.get("/api/oois")
    def oois(
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        node_id: str | None = None,
        limit: int = 10_000,
        _user: str = Depends(operator),
    ) -> Response:
        if not 1 <= limit <= 100_000:
            raise HTTPException(status_code=422, detail="limit must be 1..100000")
        return _json(store.oois(
            since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, node_id=node_id,
            limit=limit,
        ))  # fmt: skip

    @app.get("/api/nodes")
    def nodes(_user: str = Depends(operator)) -> list[dict[str, Any]]:
        return store.nodes()

    @app.get("/api/live")
    def live(node_id: str | None = None, _user: str = Depends(operator)) -> list[dict[str, Any]]:
        return store.live_positions(node_id)

    @app.get("/api/site")
    def site_plan(_user: str = Depends(operator)) -> dict[str, Any] | None:
        return site

    @app.get("/api/status")
    def service_status(_user: str = Depends(operator)) -> dict[str, Any]:
        return {"counts": store.counts(), **(status() if status else {})}

    @app.get("/api/stream")
    async def stream(request: Request, _user: str = Depends(operator)) -> StreamingResponse:
        token, _ = _token(request)
        first = await run_in_threadpool(store.max_event_id)
        sub = hub.subscribe()

        async def messages() -> Any:
            try:
                yield sse_message("hello", {"max_event_id": first})
                while True:
                    try:
                        msg = await asyncio.wait_for(sub.queue.get(), 15.0)
                    except TimeoutError:
                        msg = ": keep-alive\n\n"
                    if msg is None or sessions.user(token) is None:
                        return  # the service stops, or the session ended (logout, expiry)
                    yield msg
            finally:
                hub.unsubscribe(sub)

        return StreamingResponse(
            messages(), media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )  # fmt: skip

    return app
