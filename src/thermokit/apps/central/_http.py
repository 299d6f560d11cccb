"""The central's HTTP API (FastAPI): login, events, nodes, live positions.

Every route but ``POST /api/login`` needs a session: the ``thermokit_session`` cookie the
login sets, or ``Authorization: Bearer TOKEN`` with the token it returns. Without one a
route answers 401. The operator dashboard (a later issue) is built on these routes.

No ``from __future__ import annotations`` here: FastAPI reads the route functions'
annotations at run time, and the names they use are imported inside :func:`make_app`.
"""

from typing import Any

from thermokit.apps.central._auth import Sessions
from thermokit.store import Store, StoreUnavailableError

COOKIE = "thermokit_session"


def make_app(store: Store, sessions: Sessions, status: Any = None) -> Any:
    """Build the FastAPI application over a store.

    Parameters
    ----------
    store : Store
        Read only here (the service's ingest loop writes).
    sessions : Sessions
        Operators and their sessions.
    status : callable, optional
        Returns a JSON-able dict of the service's counters (``GET /api/status``).
    """
    from fastapi import Depends, FastAPI, HTTPException, Request, Response
    from fastapi.responses import JSONResponse
    from pydantic import BaseModel

    app = FastAPI(title="thermokit central", docs_url=None, redoc_url=None, openapi_url=None)

    class Login(BaseModel):
        username: str
        password: str

    def operator(request: Request) -> str:
        token = request.cookies.get(COOKIE)
        auth = request.headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            token = auth[7:].strip()
        user = sessions.user(token)
        if user is None:
            raise HTTPException(
                status_code=401,
                detail="log in first: POST /api/login with username and password",
                headers={"WWW-Authenticate": "Bearer"},
            )
        return user

    @app.exception_handler(StoreUnavailableError)
    def _unavailable(_request: Request, exc: StoreUnavailableError) -> JSONResponse:
        return JSONResponse(status_code=503, content={"detail": str(exc)})

    @app.post("/api/login")
    def login(body: Login, response: Response) -> dict[str, str]:
        token = sessions.login(body.username, body.password)
        if token is None:
            raise HTTPException(status_code=401, detail="wrong user name or password")
        response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return {"token": token, "username": body.username}

    @app.post("/api/logout")
    def logout(request: Request, response: Response, user: str = Depends(operator)) -> dict:
        token = request.cookies.get(COOKIE) or request.headers.get("authorization", "")[7:]
        sessions.logout(token.strip())
        response.delete_cookie(COOKIE)
        return {"logged_out": user}

    @app.get("/api/events")
    def events(
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        node_id: str | None = None,
        kind: str | None = None,
        after_id: int | None = None,
        limit: int = 1000,
        _user: str = Depends(operator),
    ) -> list[dict[str, Any]]:
        if not 1 <= limit <= 100_000:
            raise HTTPException(status_code=422, detail="limit must be 1..100000")
        kinds = kind.split(",") if kind else None
        return store.events(
            since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, node_id=node_id,
            kind=kinds, after_id=after_id, limit=limit,
        )  # fmt: skip

    @app.get("/api/nodes")
    def nodes(_user: str = Depends(operator)) -> list[dict[str, Any]]:
        return store.nodes()

    @app.get("/api/live")
    def live(node_id: str | None = None, _user: str = Depends(operator)) -> list[dict[str, Any]]:
        return store.live_positions(node_id)

    @app.get("/api/status")
    def service_status(_user: str = Depends(operator)) -> dict[str, Any]:
        return {"counts": store.counts(), **(status() if status else {})}

    return app
