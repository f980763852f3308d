"""The web viewer: routes and files (TestClient), the standalone page of `plan --html`, and the
page itself in headless Chromium (marker ``browser``; skipped without chromium or playwright)."""

from __future__ import annotations

import json
import os
import re
import shutil

import numpy as np
import pytest
from fastapi.testclient import TestClient
from live import live_service

from multigrasp.cli import main
from multigrasp.examples import sample_path
from multigrasp.service.app import create_app
from multigrasp.service.settings import Settings

TOKEN = "s3cret-viewer"
BACKGROUND = (27, 31, 36)  # viewer.js BACKGROUND 0x1b1f24


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(data_dir=tmp_path_factory.mktemp("data"), api_token=TOKEN, pool_size=1)
    with TestClient(create_app(settings)) as c:
        yield c


def test_viewer_files_need_no_token(client):
    r = client.get("/viewer")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', html).group(1))
    for url in imports["imports"].values():  # every module the page maps is served
        assert url.startswith("/viewer/static/vendor/")
        assert client.get(url).status_code == 200
    for rel in ("static/viewer.js", "static/viewer.css", "static/vendor/three.core.js"):
        assert client.get(f"/viewer/{rel}").status_code == 200
    # No CDN: the page names no external host.
    assert not re.search(r'(src|href)="(https?:)?//', html)
    config = client.get("/viewer/config.json").json()
    assert config["token_required"] is True and "inspire" in config["hands"]
    assert {s["name"] for s in config["samples"]} >= {"tabletop", "household", "clutter"}
    ply = client.get("/viewer/samples/household.ply")
    assert ply.status_code == 200 and ply.content == sample_path("household").read_bytes()
    pose = client.get("/viewer/samples/household.json").json()["camera_pose"]
    assert np.asarray(pose).shape == (4, 4)
    # The API itself still needs the token.
    r = client.post("/v1/grasps", json={"cloud": {"points": [[0, 0, 1]] * 20}})
    assert r.status_code == 401


@pytest.mark.parametrize(
    "path",
    ["/viewer/static/../app.py", "/viewer/static/%2e%2e/__init__.py", "/viewer/static/nope.js",
     "/viewer/samples/../../pyproject.toml", "/viewer/samples/household.txt",
     "/viewer/samples/secret.ply"],
)  # fmt: skip
def test_viewer_serves_only_its_files(client, path):
    r = client.get(path)
    assert r.status_code == 404
    assert r.headers["content-type"].startswith("application/problem+json")


def test_plan_html_is_standalone(tmp_path, capsys):
    out = tmp_path / "plan.html"
    ply = sample_path("household")
    argv = ["plan", str(ply), "--camera-pose", str(ply.with_suffix(".json")), "--top-k", "3"]
    assert main([*argv, "--html", str(out)]) == 0
    html = out.read_text()
    data = json.loads(re.search(r'id="mg-data">(.*?)</script>', html, re.S).group(1))
    assert len(data["body"]["grasps"]) >= 1 and data["body"]["grasps"][0]["geometry"]
    pts = np.frombuffer(__import__("base64").b64decode(data["points_b64"]), "<f4")
    assert pts.size % 3 == 0 and 10_000 < pts.size // 3 <= 120_000
    assert not re.search(r'(src|href)="(https?:)?//', html) and "<base" not in html
    assert 1_000_000 < len(html) < 8_000_000
    assert "rank" in capsys.readouterr().out  # the table is still printed


# ------------------------------------------------------------------------------ in Chromium
def _chromium() -> str | None:
    return os.environ.get("MULTIGRASP_CHROMIUM") or shutil.which("chromium")



@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        # SwiftShader gives WebGL without a GPU; this Chromium enables it only on request.
        b = p.chromium.launch(executable_path=exe, args=["--enable-unsafe-swiftshader"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):

    settings = Settings(data_dir=tmp_path_factory.mktemp("data"), api_token=TOKEN, pool_size=1)
    with live_service(settings) as url:
        yield url


def _watch(page) -> list:
    """Failed requests, 4xx/5xx answers and page errors, as they happen."""
    bad: list = []
    page.on("requestfailed", lambda r: bad.append(("failed", r.url)))
    page.on("response", lambda r: r.status >= 400 and bad.append((r.status, r.url)))
    page.on("pageerror", lambda e: bad.append(("pageerror", str(e))))
    return bad


_PIXELS = """([br, bg, bb]) => {
  const src = document.getElementById('view');
  const c = document.createElement('canvas');
  c.width = src.width; c.height = src.height;
  const ctx = c.getContext('2d');
  ctx.drawImage(src, 0, 0);
  const d = ctx.getImageData(0, 0, c.width, c.height).data;
  let lit = 0, orange = 0;
  for (let i = 0; i < d.length; i += 4) {
    const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
    if (Math.abs(r - br) + Math.abs(g - bg) + Math.abs(b - bb) > 40) lit++;
    if (r > 150 && g > 50 && g < 170 && b < 90 && r - b > 100) orange++;
  }
  return { total: d.length / 4, lit, orange };
}"""


def _check_selection(page, index: int) -> dict:
    page.locator(f"[data-grasp-index='{index}']").click()
    assert page.get_attribute("body", "data-selected") == str(index)
    selected = page.locator("#grasps li.selected")
    assert selected.count() == 1 and selected.get_attribute("data-grasp-index") == str(index)
    return page.evaluate(_PIXELS, list(BACKGROUND))


@pytest.mark.browser
def test_viewer_plans_a_sample_in_chromium(browser, server, tmp_path):
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    bad = _watch(page)
    page.goto(f"{server}/viewer")
    page.wait_for_selector("body[data-status=ready]", timeout=20_000)
    assert page.locator("#auth").is_visible()  # the service has a token: the page asks for it
    page.fill("#token", TOKEN)
    page.select_option("#sample", "household")
    page.click("#load-sample")
    page.wait_for_function("!document.querySelector('#plan').disabled", timeout=20_000)
    assert "40000 points" in page.inner_text("#cloud-info")
    assert json.loads(page.input_value("#pose"))[3] == [0, 0, 0, 1]
    page.fill("#top-k", "5")
    page.click("#plan")
    page.wait_for_selector("body[data-status=planned]", timeout=90_000)
    items = page.locator("#grasps [data-grasp-index]")
    assert 1 <= items.count() <= 5
    assert "#1" in items.nth(0).inner_text() and "approach" in items.nth(0).inner_text()
    px = _check_selection(page, items.count() - 1)
    assert px["lit"] > 0.2 * px["total"], px  # the cloud and the hands are drawn
    assert px["orange"] > 200, px  # the highlighted hand
    page.screenshot(path=str(tmp_path / "viewer.png"))
    assert bad == [], bad
    page.close()


@pytest.mark.browser
def test_standalone_html_in_chromium(browser, tmp_path):
    out = tmp_path / "plan.html"
    ply = sample_path("household")
    argv = ["plan", str(ply), "--camera-pose", str(ply.with_suffix(".json")), "--top-k", "4"]
    assert main([*argv, "--html", str(out)]) == 0
    page = browser.new_page(viewport={"width": 1000, "height": 640})
    bad = _watch(page)
    page.goto(out.as_uri())
    page.wait_for_selector("body[data-status=planned]", timeout=30_000)
    n = page.locator("#grasps [data-grasp-index]").count()
    assert n >= 1
    px = _check_selection(page, n - 1)
    assert px["lit"] > 0.2 * px["total"] and px["orange"] > 200, px
    assert bad == [], bad
    page.close()


@pytest.mark.browser
def test_viewer_reads_dropped_files(browser, server, tmp_path):
    """The file picker takes .npy, .pcd and .ply (and a pose .json beside the cloud)."""
    import open3d as o3d

    from multigrasp.examples import sample

    points, pose = sample("tabletop")
    pts = points[:5000]
    np.save(tmp_path / "cloud.npy", pts.astype(np.float64))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64)))
    o3d.io.write_point_cloud(str(tmp_path / "cloud.pcd"), pcd, write_ascii=False)
    (tmp_path / "cloud.json").write_text(json.dumps({"camera_pose": pose.tolist()}))
    page = browser.new_page()
    bad = _watch(page)
    page.goto(f"{server}/viewer")
    page.wait_for_selector("body[data-status=ready]", timeout=20_000)
    for name in ("cloud.npy", "cloud.pcd"):
        page.set_input_files("#file", [str(tmp_path / name), str(tmp_path / "cloud.json")])
        page.wait_for_function(
            f"document.querySelector('#cloud-info').textContent.startsWith('{name}')"
        )
        assert "5000 points" in page.inner_text("#cloud-info")
        np.testing.assert_allclose(json.loads(page.input_value("#pose")), pose, atol=1e-6)
    page.set_input_files("#file", [str(sample_path("clutter"))])  # no pose: the field clears
    page.wait_for_function("document.querySelector('#cloud-info').textContent.startsWith('clutter')")
    assert page.input_value("#pose") == ""
    # Without the token the plan is refused and the page says why.
    page.click("#plan")
    page.wait_for_selector("body[data-status=error]", timeout=20_000)
    assert "401" in page.inner_text("#status")
    assert [b for b in bad if b[0] != 401] == [], bad
    page.close()


def test_http_example_scripts(server, monkeypatch, capsys):
    """examples/plan_http.py and examples/record_trial.py against a live service with a token."""
    import runpy
    import sys

    monkeypatch.setenv("MULTIGRASP_API_TOKEN", TOKEN)
    monkeypatch.setattr(sys, "argv", ["plan_http.py", server, "household"])
    runpy.run_module("multigrasp.examples.plan_http", run_name="__main__")
    out = capsys.readouterr().out
    assert "ranking decision-model" in out and "wrist pose" in out and "device units" in out
    monkeypatch.setattr(sys, "argv", ["record_trial.py", server, "failure"])
    runpy.run_module("multigrasp.examples.record_trial", run_name="__main__")
    assert "created True, 1 stored for inspire" in capsys.readouterr().out
