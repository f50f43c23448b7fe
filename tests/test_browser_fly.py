"""The fly and history views in real headless Chromium against `gcs serve`.

A point-mass flight of the paper mission is started from the page at 10 times real time:
the aircraft moves on the map and in the 3D view (viser, relayed by the server), pause,
resume and abort work, telemetry that stops shows as stale and then lost rather than
frozen, and the flight lands in the history with its metrics, plots and log. Every
request of the page is checked to go to the server only. Screenshots go to
``test-artifacts/``.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Page, WebSocketRoute

from tests.support.browser import (
    DEADLINE_MS,
    HostGuard,
    PageErrors,
    Server,
    artifact,
    connect_simulator,
    gcs_serve,
    guarded_browser,
    open_mission_in_fly_view,
)
from tests.support.wait import wait_until

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.timeout(600)]


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve("--vehicle", "jsbsim") as s:
        yield s


@pytest.fixture(scope="module")
def context(server: Server) -> Iterator[tuple[Any, HostGuard]]:
    with guarded_browser(server) as ctx:
        yield ctx


class TelemetryTap:
    """Sits between the page and /ws/telemetry; ``hold`` stops what the server sends."""

    def __init__(self) -> None:
        self.hold = False
        self.forwarded = 0

    def __call__(self, ws: WebSocketRoute) -> None:
        server = ws.connect_to_server()

        def down(message: str | bytes) -> None:
            if not self.hold:
                self.forwarded += 1
                ws.send(message)

        server.on_message(down)
        ws.on_message(lambda message: server.send(message))


class FrameCounter:
    """Counts the messages viser sends to the 3D view (through the server's relay)."""

    def __init__(self, page: Page) -> None:
        self.frames = 0
        self.urls: list[str] = []
        page.on("websocket", self._socket)

    def _socket(self, ws: Any) -> None:
        self.urls.append(ws.url)
        if "/viser" in ws.url:
            ws.on("framereceived", self._frame)

    def _frame(self, _: Any) -> None:
        self.frames += 1


def aircraft_xy(page: Page) -> tuple[float, float] | None:
    """Where the aircraft is drawn on the map (page pixels), or None."""
    return page.evaluate(
        """() => {
            const el = document.querySelector('.gcs-icon.aircraft');
            if (!el) return null;
            const r = el.getBoundingClientRect();
            return [r.x + r.width / 2, r.y + r.height / 2];
        }"""
    )


def flight_state(page: Page) -> str:
    return page.locator("#flight-pill").get_attribute("data-state") or ""


@pytest.mark.slow
def test_simulator_flight_from_the_page_moves_pauses_resumes_aborts(
    context: tuple[Any, HostGuard], server: Server, tmp_path: Path
) -> None:
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    errors = PageErrors(page)
    frames = FrameCounter(page)
    tap = TelemetryTap()
    page.route_web_socket("**/ws/telemetry", tap)

    # The fly view: the 3D view loads, the point-mass simulator is chosen and connected.
    open_mission_in_fly_view(page, server, "paper_mission")
    connect_simulator(page, "pointmass")
    scene = page.frame_locator("#scene-frame")
    scene.locator("canvas").first.wait_for()
    page.locator("#speed-select").select_option("10")
    page.locator("#laps-input").fill("20")

    # Start: the flight flies, the aircraft moves on the map and the 3D view gets updates.
    page.locator("#btn-start").click()
    page.wait_for_function(
        "() => document.querySelector('#flight-pill').dataset.state === 'flying'"
    )
    page.locator(".gcs-icon.aircraft").wait_for()
    first = aircraft_xy(page)
    assert first is not None
    frames_before = frames.frames
    scene_before = page.locator("#scene-frame").screenshot()

    def moved() -> bool:
        second = aircraft_xy(page)
        return second is not None and abs(second[0] - first[0]) + abs(second[1] - first[1]) > 5

    wait_until(moved, DEADLINE_MS / 1e3, "the aircraft to move on the map")
    wait_until(
        lambda: page.evaluate("() => gcs.fly.trail.length") > 10, DEADLINE_MS / 1e3, "a trail"
    )

    def streamed() -> bool:
        page.evaluate("() => 0")  # a call into the page lets Playwright deliver frame events
        return frames.frames > frames_before + 10

    wait_until(streamed, DEADLINE_MS / 1e3, "viser to stream the flight to the 3D view")
    scene_after = page.locator("#scene-frame").screenshot()
    assert scene_after != scene_before, "the 3D view changes"
    assert page.locator("#link-pill").get_attribute("data-state") == "live"
    airspeed = page.locator("#status-grid dd[data-field=airspeed]").inner_text()
    assert airspeed.endswith("m/s") and float(airspeed.split()[0]) > 10
    page.screenshot(path=artifact("fly.png"))

    # Telemetry that stops is shown as stale, then lost; it comes back as live.
    tap.hold = True
    page.wait_for_function("() => document.querySelector('#link-pill').dataset.state === 'stale'")
    assert page.locator("#telemetry-banner").inner_text().startswith("Telemetry stale")
    assert page.locator(".gcs-icon.aircraft.stale").count() == 1
    page.wait_for_function("() => document.querySelector('#link-pill').dataset.state === 'lost'")
    assert "LOST" in page.locator("#telemetry-banner").inner_text()
    page.screenshot(path=artifact("fly-telemetry-lost.png"))
    tap.hold = False
    page.wait_for_function("() => document.querySelector('#link-pill').dataset.state === 'live'")

    # Pause: the flight loiters where it is; resume; abort.
    flight_id = page.evaluate("() => gcs.fly.flight.id")
    page.locator("#btn-pause").click()
    page.wait_for_function(
        "() => document.querySelector('#flight-pill').dataset.state === 'paused'"
    )
    assert server.get(f"/api/flights/{flight_id}")["state"] == "paused"
    assert page.locator("#btn-resume").is_enabled() and page.locator("#btn-pause").is_disabled()
    page.locator("#btn-resume").click()
    page.wait_for_function(
        "() => document.querySelector('#flight-pill').dataset.state === 'flying'"
    )
    assert server.get(f"/api/flights/{flight_id}")["state"] == "flying"
    page.locator("#btn-abort").click()
    page.wait_for_function(
        "() => document.querySelector('#flight-pill').dataset.state === 'aborted'"
    )
    done = wait_until(
        lambda: (f := server.get(f"/api/flights/{flight_id}"))["metrics"] and f,
        DEADLINE_MS / 1e3,
        "metrics",
    )
    assert done["state"] == "aborted"
    assert page.locator("#btn-start").is_enabled()

    # History: the flight with its metrics, plots and log.
    page.locator("a[data-tab=history]").click()
    row = page.locator(f"#flights-table tr[data-id='{flight_id}']")
    row.wait_for()
    row.click()
    detail = page.locator("#flight-detail")
    detail.locator("dl.metrics").wait_for()
    text = detail.inner_text()
    rmse = f"{done['metrics']['rmse_pos_m']:.3f} m"
    assert "RMSE position" in text and rmse in text and "Roll range" in text
    past = f"{100 * done['metrics']['over_bank_fraction']:.1f} % of the flight"
    assert "Past the bank limit" in text and past in text, text
    assert "Solve time mean" in text
    page.wait_for_function(
        "() => [...document.querySelectorAll('#flight-detail .plots img')]"
        ".some(img => img.complete && img.naturalWidth > 100)",
    )
    with page.expect_download() as download:
        detail.locator(".downloads a", has_text="Flight log").click()
    log = tmp_path / download.value.suggested_filename
    download.value.save_as(log)
    rows = list(csv.reader(io.StringIO(log.read_text())))
    assert len(rows) > 100, "the 100 Hz flight log"
    page.screenshot(path=artifact("history.png"))

    assert not [u for u in frames.urls if not u.startswith(server.url.replace("http", "ws"))]
    page.close()
    guard.assert_clean()
    errors.assert_clean()


def test_a_wind_stronger_than_the_turns_were_planned_for_is_a_warning_on_the_page(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    """The paper mission (its turns fly in up to 3.6 m/s) in 8 m/s of simulated wind: the
    flight's notice is listed among the vehicle messages as a warning, with what would
    fly."""
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    errors = PageErrors(page)
    open_mission_in_fly_view(page, server, "paper_mission")
    connect_simulator(page, "pointmass")
    page.locator("#wind-speed").fill("8")
    page.locator("#wind-from").fill("0")
    page.locator("#speed-select").select_option("10")
    page.locator("#btn-start").click()
    warning = page.locator("#fly-messages li.vehicle-message.warn", has_text="wind_over_plan")
    warning.wait_for(timeout=DEADLINE_MS)
    text = warning.inner_text()
    assert "48 deg of bank" in text and "plan_wind_m_s 8" in text and "70.5 m" in text, text
    page.locator("#btn-abort").click()
    page.wait_for_function(
        "() => ['aborted', 'completed'].includes("
        "document.querySelector('#flight-pill').dataset.state)",
        timeout=DEADLINE_MS,
    )
    errors.assert_clean()
    page.close()


def test_a_real_vehicle_needs_a_confirmation_to_start(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    """The page as it is with a MAVLink vehicle connected (its status answered here)."""
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    real = {
        "spec": "mavlink:udpin:0.0.0.0:14540",
        "backend": "mavlink",
        "simulated": False,
        "connected": True,
        "flying": False,
        "error": "",
        "link": {
            "connected": True,
            "last_heartbeat_age_s": 0.4,
            "messages_per_s": 212.0,
            "loss_fraction": 0.01,
        },
        "state": None,
    }
    page.route(
        "**/api/vehicle/status",
        lambda route: route.fulfill(json=real),
    )
    starts: list[dict[str, Any]] = []

    def start(route: Any) -> None:
        if route.request.method != "POST":
            route.continue_()
            return
        starts.append(route.request.post_data_json)
        route.fulfill(status=409, json={"detail": "test: no flight started"})

    page.route("**/api/flights", start)
    page.goto(server.url + "/#fly&mission=2")
    page.wait_for_selector("body.ready")
    # A connection string the server cannot parse: said in words, nothing connected.
    page.locator("#backend-select").select_option("mavlink")
    page.locator("#connection-input").fill("udpin:1.2.3")
    page.locator("#btn-connect").click()
    page.wait_for_function(
        "() => document.querySelector('#vehicle-error').textContent.includes('HOST:PORT')"
    )
    page.wait_for_function(
        "() => document.querySelector('#btn-start').textContent.includes('real')"
    )
    assert page.locator("#speed-select").is_disabled()
    assert "212 msg/s" in page.locator("#status-grid dd[data-field=link]").inner_text()

    page.locator("#btn-start").click()
    dialog = page.locator(".dialog")
    dialog.wait_for()
    assert "real aircraft" in dialog.inner_text()
    fly = dialog.locator("button[data-value=true]")
    assert fly.is_disabled(), "not before the operator ticks the box"
    dialog.locator("button[data-value=false]").click()
    assert not starts, "cancel sends nothing"

    page.locator("#btn-start").click()
    dialog.locator("input[type=checkbox]").check()
    dialog.locator("button[data-value=true]").click()
    page.locator("#flight-error").wait_for(state="visible")
    assert starts == [
        {
            "mission_id": 2,
            "revision": 1,
            "speed": 1.0,
            "laps": 1,
            "wind": None,
            "aircraft": "bixler3",
            "confirm": True,
        }
    ]
    assert "test: no flight started" in page.locator("#flight-error").inner_text()
    page.close()
