"""multigrasp.viewer: the web page that draws a cloud with its planned, posed hands.

The service serves it at ``GET /viewer`` (``service/viewer.py``); ``multigrasp plan --html``
writes the same page as one standalone file, with the plan, the cloud and every script inlined.
three.js is vendored from npm in ``static/vendor/`` (MIT; no CDN, so it works offline).
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

__all__ = ["STATIC", "page", "standalone_html", "static_files"]

STATIC = Path(__file__).resolve().parent / "static"

#: Import-map specifier → vendored file. three.module.js imports './three.core.js', which the
#: served page resolves by URL; the standalone page maps it to a specifier of its own.
_MODULES = {
    "three": "three.module.js",
    "three/addons/OrbitControls.js": "OrbitControls.js",
    "three/addons/PLYLoader.js": "PLYLoader.js",
    "three/addons/PCDLoader.js": "PCDLoader.js",
}
_CORE = "mg-three-core"

#: Points drawn by a standalone page: enough to see every object, small enough to open fast.
MAX_DISPLAY_POINTS = 120_000


def static_files() -> dict[str, Path]:
    """Every file the served page may load, by its path under ``static/``."""
    return {p.relative_to(STATIC).as_posix(): p for p in STATIC.rglob("*") if p.is_file()}


def _template(head: str, app: str) -> str:
    html = (STATIC / "index.html").read_text(encoding="utf-8")
    return html.replace("{{HEAD}}", head).replace("{{APP}}", app)


def page(base: str = "/viewer/") -> str:
    """The served page; ``base`` is the URL of the viewer's folder (ends with '/'), so scripts,
    samples and ``../v1/grasps`` resolve behind a path prefix too."""
    imports = {name: f"{base}static/vendor/{file}" for name, file in _MODULES.items()}
    head = (
        f'<base href="{base}">\n'
        f'<script type="importmap">{json.dumps({"imports": imports})}</script>\n'
        '<link rel="stylesheet" href="static/viewer.css">'
    )
    return _template(head, '<script type="module" src="static/viewer.js"></script>')


def _data_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode()).decode()


def _inline_json(obj) -> str:
    """JSON safe inside a <script> element (no '</' can close it)."""
    return json.dumps(obj, separators=(",", ":")).replace("</", "<\\/")


def standalone_html(body: dict, points: np.ndarray, name: str = "cloud") -> str:
    """One self-contained HTML file showing a plan.

    Args:
        body: a plan response (``plan_response(..., include_geometry=True)`` draws the hands).
        points: (N,3) cloud in the frame of the plan's poses (m); at most
            ``MAX_DISPLAY_POINTS`` are kept (a seeded uniform subsample).
        name: shown as the cloud's name.

    Returns:
        The HTML text (three.js inlined as data: URL modules; opens from disk, offline).
    """
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    if len(pts) > MAX_DISPLAY_POINTS:
        keep = np.random.default_rng(0).choice(len(pts), MAX_DISPLAY_POINTS, replace=False)
        pts = pts[np.sort(keep)]
    vendor = STATIC / "vendor"
    imports = {}
    for spec, file in _MODULES.items():
        src = (vendor / file).read_text(encoding="utf-8")
        imports[spec] = _data_url(src.replace("'./three.core.js'", f"'{_CORE}'"))
    imports[_CORE] = _data_url((vendor / "three.core.js").read_text(encoding="utf-8"))
    data = {"name": name, "body": body, "points_b64": base64.b64encode(pts.tobytes()).decode()}
    css = (STATIC / "viewer.css").read_text(encoding="utf-8")
    head = (
        f'<script type="importmap">{_inline_json({"imports": imports})}</script>\n'
        f"<style>\n{css}</style>\n"
        f'<script type="application/json" id="mg-data">{_inline_json(data)}</script>'
    )
    js = (STATIC / "viewer.js").read_text(encoding="utf-8")
    return _template(head, f'<script type="module">\n{js}</script>')
