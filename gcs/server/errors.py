"""Errors as HTTP answers: every 422 names the item and the reason.

A mission that fails validation (:class:`gcs.mission.MissionError`) and a request body
that fails its pydantic model (:class:`fastapi.exceptions.RequestValidationError`) give
the same body: ``{"detail": "<one line>", "problems": [{"item", "field", "reason",
"kind"}]}``. Refusals (not found, busy, conflict) give ``{"detail": "<one line>"}``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs.mission import MissionError
from gcs.planner.plan import PlanningError

from .models import ProblemResponse
from .storage import ConflictError, NotFoundError
from .workers import FlightBusyError, NotFlyingError

_ITEM_KINDS = ("waypoint", "loiter")


def problem(item: int | None, field: str, reason: str, kind: str | None = None) -> dict[str, Any]:
    return {"item": item, "field": field, "reason": reason, "kind": kind}


def problem_response(problems: list[dict[str, Any]], detail: str | None = None) -> JSONResponse:
    first = problems[0] if problems else problem(None, "request", "invalid request")
    if detail is None:
        where = f"item {first['item']}: " if first["item"] is not None else ""
        detail = where + first["reason"]
        if len(problems) > 1:
            detail += f" (and {len(problems) - 1} more)"
    return JSONResponse({"detail": detail, "problems": problems}, status_code=422)


def mission_problems(err: MissionError) -> list[dict[str, Any]]:
    return [problem(p.item, p.field, p.reason, p.kind) for p in err.problems]


def validation_problems(errors: Iterable[Any], body: object = None) -> list[dict[str, Any]]:
    """pydantic's error list as problems: ``body.items.3.loiter.radius_m`` is item 3.

    ``body``: the request's body as sent, to say where JSON that does not parse breaks.
    """
    out = []
    for e in errors:
        if e.get("type") == "json_invalid":
            # Its loc is ("body", offset): the offset is where, not a field.
            out.append(problem(None, "body", _malformed_json(e, body)))
            continue
        loc = [part for part in e.get("loc", ()) if part != "body"]
        item = kind = None
        if len(loc) >= 2 and loc[0] == "items" and isinstance(loc[1], int):
            item = loc[1]
            loc = loc[2:]
            if loc and loc[0] in _ITEM_KINDS:
                kind = loc[0]
                loc = loc[1:]
        field = ".".join(str(part) for part in loc) or "body"
        out.append(problem(item, field, f"{field}: {e.get('msg', 'invalid')}", kind))
    return out


def _malformed_json(error: Any, body: object) -> str:
    """``body: malformed JSON at line 1, column 9 (character 8): Expecting value``."""
    loc = error.get("loc", ())
    offset = loc[1] if len(loc) > 1 and isinstance(loc[1], int) else None
    where = ""
    if offset is not None:
        where = f" at character {offset}"
        if isinstance(body, str) and 0 <= offset <= len(body):
            line = body.count("\n", 0, offset) + 1
            column = offset - body.rfind("\n", 0, offset)
            where = f" at line {line}, column {column} (character {offset})"
    reason = (error.get("ctx") or {}).get("error")
    return f"body: malformed JSON{where}" + (f": {reason}" if reason else "")


def install(app: FastAPI) -> None:
    """Register the handlers that turn domain exceptions into answers."""

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        return problem_response(validation_problems(exc.errors(), exc.body))

    @app.exception_handler(MissionError)
    async def _mission(_: Request, exc: MissionError) -> JSONResponse:
        return problem_response(mission_problems(exc), str(exc))

    @app.exception_handler(PlanningError)
    async def _planning(_: Request, exc: PlanningError) -> JSONResponse:
        return problem_response([problem(None, "plan", str(exc))], f"cannot plan: {exc}")

    @app.exception_handler(NotFoundError)
    async def _not_found(_: Request, exc: NotFoundError) -> JSONResponse:
        return JSONResponse({"detail": f"no such {exc.args[0]}"}, status_code=404)

    @app.exception_handler(ConflictError)
    async def _conflict(_: Request, exc: ConflictError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(FlightBusyError)
    async def _busy(_: Request, exc: FlightBusyError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(NotFlyingError)
    async def _not_flying(_: Request, exc: NotFlyingError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(PermissionError)
    async def _confirm(_: Request, exc: PermissionError) -> JSONResponse:
        return problem_response([problem(None, "confirm", str(exc))])

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code == 405:
            # Starlette names the methods of the first route that matched the path
            # only (GET of /api/missions, not GET, POST): name them all.
            allowed = allowed_methods(request) or [
                m.strip() for m in (exc.headers or {}).get("Allow", "").split(",") if m.strip()
            ]
            return JSONResponse(
                {"detail": f"{request.method} is not one of {', '.join(allowed)} here"},
                405,
                headers={"Allow": ", ".join(allowed)},
            )
        if exc.status_code == 400:
            # A body that cannot be parsed at all (FastAPI's 400) is bad input like any
            # other: the 422 every route documents, naming the body.
            return problem_response([problem(None, "body", f"body: {exc.detail}")])
        if exc.status_code in (204, 304):
            return Response(status_code=exc.status_code, headers=exc.headers)
        return JSONResponse({"detail": exc.detail}, exc.status_code, headers=exc.headers)


def allowed_methods(request: Request) -> list[str]:
    """Every method the OpenAPI document lists for this request's path."""
    path = request.url.path
    methods: set[str] = set()
    for pattern, path_methods in _path_patterns(request.app):
        if pattern.fullmatch(path):
            methods.update(path_methods)
    return sorted(methods)


def _path_patterns(app: Any) -> list[tuple[re.Pattern[str], set[str]]]:
    cached = getattr(app.state, "path_patterns", None)
    if cached is None:
        cached = []
        for template, operations in app.openapi().get("paths", {}).items():
            regex = re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(template))
            cached.append((re.compile(regex), {m.upper() for m in operations}))
        app.state.path_patterns = cached
    return cached


def document_problems(schema: dict[str, Any]) -> dict[str, Any]:
    """The OpenAPI document with every 422 answer described as it is sent: the one
    :class:`ProblemResponse` body (FastAPI's default describes its own error list)."""
    ref = {"$ref": "#/components/schemas/ProblemResponse"}
    for operations in schema.get("paths", {}).values():
        for operation in operations.values():
            answer = operation.get("responses", {}).get("422")
            if answer is not None:
                answer["content"] = {"application/json": {"schema": ref}}
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components.setdefault(
        "ProblemResponse",
        ProblemResponse.model_json_schema(ref_template="#/components/schemas/{model}"),
    )
    for name, model in (
        ProblemResponse.model_json_schema(ref_template="#/components/schemas/{model}")
        .get("$defs", {})
        .items()
    ):
        components.setdefault(name, model)
    components.get("ProblemResponse", {}).pop("$defs", None)
    for unused in ("HTTPValidationError", "ValidationError"):
        components.pop(unused, None)
    return schema


#: The answers routes may give besides success, for the OpenAPI document.
REFUSALS: dict[int | str, dict[str, Any]] = {
    404: {"description": "No such mission, revision or flight"},
    422: {"description": "Invalid request: the item and the reason"},
}
