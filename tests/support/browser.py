"""The browser tests' helpers: `gcs serve`, headless Chromium, a guard on every request.

The browser tests drive Debian's Chromium through Playwright's Python API
against `gcs serve` started on a free loopback port with a temporary data directory.
Every request the page makes goes through :class:`HostGuard`, which lets through only
the server's own origin and remembers anything else (a CDN, a tile server, a font
host), so a test fails if the page reaches for another host.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
from playwright.sync_api import sync_playwright

from tests.support.server import EXAMPLES, ROOT, spawn_server

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--disable-quic",
]
#: Playwright's deadline for every wait and action (its own default is 30 s): what the
#: page waits for comes from `gcs serve`, which plans and flies, and a loaded machine can
#: take its time; a page that never gets there still fails.
DEADLINE_MS = 120_000
ARTIFACTS = ROOT / "test-artifacts"
EXAMPLES_DIR = EXAMPLES
VIEWPORT = {"width": 1440, "height": 900}


def artifact(name: str) -> Path:
    """A path in the git-ignored ``test-artifacts/`` folder (created on demand)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS / name


@dataclass
class Server:
    """A running `gcs serve`: base URL, data directory, and a REST client on it."""

    url: str
    data_dir: Path
    client: httpx.Client

    def get(self, path: str) -> Any:
        response = self.client.get(path)
        response.raise_for_status()
        return response.json()


@contextlib.contextmanager
def gcs_serve(*args: str) -> Iterator[Server]:
    """`gcs serve` on a free port with a fresh data directory (removed afterwards)."""
    data_dir = Path(tempfile.mkdtemp(prefix="gcs-browser-"))
    try:
        with (
            spawn_server(data_dir, *args) as (_, url),
            httpx.Client(base_url=url, timeout=30.0) as client,
        ):
            yield Server(url, data_dir, client)
    finally:
        shutil.rmtree(data_dir, ignore_errors=True)


@contextlib.contextmanager
def chromium(playwright: Any) -> Iterator[Any]:
    """A persistent Chromium context on a fresh user-data directory."""
    if not CHROMIUM.exists():
        # A failure, not a skip: CI must not pass without the browser tests.
        raise RuntimeError(
            f"Debian's chromium is missing at {CHROMIUM}: run scripts/ensure-test-system-deps"
        )
    profile = tempfile.mkdtemp(prefix="gcs-chromium-")
    context = playwright.chromium.launch_persistent_context(
        profile,
        executable_path=str(CHROMIUM),
        args=CHROMIUM_FLAGS,
        headless=True,
        viewport=VIEWPORT,
        accept_downloads=True,
    )
    context.set_default_timeout(DEADLINE_MS)
    try:
        yield context
    finally:
        context.close()
        shutil.rmtree(profile, ignore_errors=True)


@dataclass
class HostGuard:
    """Routes every request of a browser context: the server's origin passes, others fail.

    ``foreign`` lists the URLs of requests (HTTP and websocket) to any other host, which
    were aborted; ``requests`` counts the ones let through.
    """

    origin: str
    foreign: list[str] = field(default_factory=list)
    requests: int = 0

    def install(self, context: Any) -> None:
        context.route("**/*", self._route)

    def watch(self, page: Any) -> None:
        page.on("websocket", lambda ws: self._check(ws.url, websocket=True))

    def _netloc(self, url: str) -> str:
        parts = urlsplit(url)
        return parts.netloc

    def _check(self, url: str, websocket: bool = False) -> bool:
        if url.startswith(("data:", "blob:", "about:")):
            return True
        if self._netloc(url) == self._netloc(self.origin):
            return True
        self.foreign.append(("ws " if websocket else "") + url)
        return False

    def _route(self, route: Any) -> None:
        if self._check(route.request.url):
            self.requests += 1
            route.continue_()
        else:
            route.abort("blockedbyclient")

    def assert_clean(self) -> None:
        assert not self.foreign, f"the page reached other hosts: {self.foreign[:10]}"


@contextlib.contextmanager
def guarded_browser(server: Server) -> Iterator[tuple[Any, HostGuard]]:
    """A Chromium context whose pages reach only ``server``, checked when it closes."""
    with sync_playwright() as pw, chromium(pw) as ctx:
        guard = HostGuard(server.url)
        guard.install(ctx)
        yield ctx, guard
        guard.assert_clean()


class PageErrors:
    """What went wrong in a page: uncaught exceptions, console errors, failed loads.

    The browser logs every 4xx answer as a console error; the API's refusals (a 422 for
    a bad import) are what some tests are about, so those are told apart by URL: a
    failed load of the page's own files, or any 5xx, is an error.
    """

    def __init__(self, page: Any) -> None:
        self.errors: list[str] = []
        page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))
        page.on("console", self._console)
        page.on("response", self._response)

    def _console(self, msg: Any) -> None:
        if msg.type == "error" and not msg.text.startswith("Failed to load resource"):
            self.errors.append(f"console: {msg.text}")

    def _response(self, response: Any) -> None:
        path = urlsplit(response.url).path
        if response.status >= 500 or (response.status >= 400 and not path.startswith("/api/")):
            self.errors.append(f"HTTP {response.status}: {response.request.method} {response.url}")

    def assert_clean(self) -> None:
        assert not self.errors, f"errors in the page: {self.errors[:10]}"


def open_page(context: Any, url: str) -> Any:
    """A new page on ``url``, once the ground station's page says it is ready."""
    page = context.new_page()
    page.goto(url)
    page.wait_for_selector("body.ready", timeout=20_000)
    return page


def open_mission_in_fly_view(page: Any, server: Server, mission: str) -> None:
    """The plan view, the example ``mission`` opened, then the fly view."""
    page.goto(server.url + "/#plan")
    page.wait_for_selector("body.ready")
    page.locator(f".mission-row[data-name='{mission}']").click()
    page.wait_for_function("(n) => gcs.draft.mission.name === n", arg=mission)
    page.locator("a[data-tab=fly]").click()
    page.wait_for_function("() => document.body.dataset.view === 'fly'")


def connect_simulator(page: Any, kind: str = "pointmass") -> None:
    """In the fly view: the simulator ``kind`` chosen and connected."""
    page.locator("#backend-select").select_option(kind)
    page.locator("#btn-connect").click()
    page.wait_for_function(
        "(k) => document.querySelector('#vehicle-spec').textContent.includes(k)", arg=kind
    )


def draft_of(page: Any) -> dict[str, Any]:
    """The editor's mission document, id and revision, read from the live page."""
    return page.evaluate(
        "() => ({id: gcs.draft.id, revision: gcs.draft.revision, dirty: gcs.draft.dirty,"
        " mission: gcs.draft.body(), selected: gcs.draft.selected})"
    )


def map_point(page: Any, lat: float, lon: float) -> tuple[float, float]:
    """Where on the screen (page pixels) the map shows ``lat, lon``."""
    box = page.locator("#map").bounding_box()
    p = page.evaluate("([lat, lon]) => gcs.map.latLngToContainerPoint([lat, lon])", [lat, lon])
    return box["x"] + p["x"], box["y"] + p["y"]


def drop_file(page: Any, selector: str, name: str, text: str) -> None:
    """Drag a file onto ``selector`` as the operating system would (drag events with files)."""
    page.evaluate(
        """([selector, name, text]) => {
            const target = document.querySelector(selector);
            const data = new DataTransfer();
            data.items.add(new File([text], name, {type: "text/plain"}));
            for (const type of ["dragenter", "dragover", "drop"]) {
                target.dispatchEvent(new DragEvent(type, {bubbles: true, cancelable: true,
                                                          dataTransfer: data}));
            }
        }""",
        [selector, name, text],
    )


def mission_equal(a: dict[str, Any], b: dict[str, Any], tol_deg: float = 1e-7) -> list[str]:
    """Differences between two mission bodies (floats to ``tol_deg``); empty when equal."""
    out: list[str] = []

    def walk(x: Any, y: Any, where: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for key in sorted(set(x) | set(y)):
                if key not in x or key not in y:
                    out.append(f"{where}.{key}: only in one")
                else:
                    walk(x[key], y[key], f"{where}.{key}")
        elif isinstance(x, list) and isinstance(y, list):
            if len(x) != len(y):
                out.append(f"{where}: {len(x)} vs {len(y)} entries")
            for i, (u, v) in enumerate(zip(x, y, strict=False)):
                walk(u, v, f"{where}[{i}]")
        elif isinstance(x, int | float) and isinstance(y, int | float) and not isinstance(x, bool):
            if abs(float(x) - float(y)) > tol_deg:
                out.append(f"{where}: {x} vs {y}")
        elif x != y:
            out.append(f"{where}: {x!r} vs {y!r}")

    walk(a, b, "mission")
    return out


def write_json(name: str, data: Any) -> Path:
    path = artifact(name)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path
