"""``GET /viewer``: the web page that plans a cloud and draws it with the posed hands.

The page and its scripts (``multigrasp.viewer``, three.js vendored) and the shipped sample
clouds (``multigrasp.examples``) need no token: they are static files. The page asks for the
token when the service has one and sends it as a bearer token with ``POST /v1/grasps``.
Not part of the API's OpenAPI document (a UI, like /docs).
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, HTMLResponse
from starlette.exceptions import HTTPException

from multigrasp.examples import SAMPLES, sample_path
from multigrasp.viewer import page, static_files

router = APIRouter(include_in_schema=False)
_FILES = static_files()


@router.get("/viewer")
def viewer_page(request: Request) -> HTMLResponse:
    """The viewer page (its URLs are relative to the app's root path)."""
    base = request.scope.get("root_path", "").rstrip("/") + "/viewer/"
    return HTMLResponse(page(base))


@router.get("/viewer/config.json")
def viewer_config(request: Request) -> dict:
    """What the page needs before the user acts: token or not, hands, samples."""
    settings = request.app.state.settings
    service = getattr(request.app.state, "service", None)
    hands = list(service.hands) if service is not None else ["inspire"]
    return {
        "token_required": settings.api_token is not None,
        "hands": hands,
        "samples": [{"name": n, "description": d} for n, d in SAMPLES.items()],
    }


@router.get("/viewer/static/{path:path}")
def viewer_static(path: str) -> FileResponse:
    """A file of the page (only the shipped ones: no path leaves the folder)."""
    file = _FILES.get(path)
    if file is None:
        raise HTTPException(404, f"no viewer file {path!r}")
    return FileResponse(file)


@router.get("/viewer/samples/{file}")
def viewer_sample(file: str) -> FileResponse:
    """A shipped sample cloud (``NAME.ply``) or its camera pose (``NAME.json``)."""
    name, _, ext = file.rpartition(".")
    if name not in SAMPLES or ext not in ("ply", "json"):
        raise HTTPException(404, f"no sample file {file!r}; samples: {', '.join(SAMPLES)}")
    media = "application/json" if ext == "json" else "application/octet-stream"
    return FileResponse(sample_path(name).with_suffix(f".{ext}"), media_type=media)
