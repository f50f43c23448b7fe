"""Flying a real vehicle from the page, at 1440, 1100 and 800 px: `gcs sitl` as the aircraft.

The page connects to `gcs sitl` over MAVLink as it would to PX4 (after a connect that is
cancelled and one that fails, both of which must leave the simulator connected before),
confirms the real-aircraft start with the facts a pilot needs, and flies the paper
mission in real time. At each width every flight control lies inside the viewport and
is the element under its own centre (nothing covers it); the latest replan and the
curvature strip change as the aircraft flies; H holds and Shift+A aborts; afterwards
the aircraft and the instruments are greyed. Screenshots go to ``test-artifacts/``.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from playwright.sync_api import Page

from gcs.server.storage import ENDED_FLIGHT_STATES
from tests.support.browser import (
    DEADLINE_MS,
    PageErrors,
    Server,
    artifact,
    connect_simulator,
    gcs_serve,
    guarded_browser,
    open_mission_in_fly_view,
)
from tests.support.server import ROOT, end_process, free_port, stderr_file
from tests.support.wait import wait_until

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(900)]

WIDTHS = (1440, 1100, 800)
PAPER_HOME = "40.592,-73.999,3.0"  # the paper mission's home: the aircraft starts above it
CONTROLS = ("#btn-start", "#btn-pause", "#btn-resume", "#btn-abort")


@contextlib.contextmanager
def gcs_sitl(port: int) -> Iterator[Callable[[], str]]:
    """`gcs sitl` (the point-mass aircraft) on one UDP port of 127.0.0.1; yields the
    tail of its log. Its stderr is a file: a pipe nobody reads fills in a long flight
    (it logs at info), and the simulator would then block on its next line."""
    with stderr_file("gcs-sitl") as (log, tail):
        proc = subprocess.Popen(
            [sys.executable, "-m", "gcs", "sitl", "--port", str(port), "--vehicle", "pointmass",
             "--home", PAPER_HOME],
            stdout=subprocess.DEVNULL,
            stderr=log,
            cwd=ROOT,
        )  # fmt: skip
        try:
            yield tail
        finally:
            end_process(proc)


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve() as s:
        yield s


def controls_clear(page: Page, selectors: tuple[str, ...]) -> list[str]:
    """Each control not wholly in the viewport, or covered at its centre: what is wrong."""
    return page.evaluate(
        """(selectors) => selectors.flatMap((sel) => {
            const el = document.querySelector(sel);
            if (!el) return [`${sel}: missing`];
            const r = el.getBoundingClientRect();
            const out = [];
            if (r.width < 8 || r.height < 8) out.push(`${sel}: ${r.width}x${r.height} px`);
            if (r.left < 0 || r.top < 0 || r.right > innerWidth || r.bottom > innerHeight)
                out.push(`${sel}: outside the viewport ${JSON.stringify(r)}`);
            const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
            if (hit !== el) out.push(`${sel}: covered by ${hit && (hit.id || hit.className)}`);
            return out;
        })""",
        list(selectors),
    )


def flight_state(page: Page) -> str:
    return page.locator("#flight-pill").get_attribute("data-state") or ""


def wait_state(page: Page, state: str) -> None:
    page.wait_for_function(
        "(s) => document.querySelector('#flight-pill').dataset.state === s", arg=state
    )


def latest_replan(page: Page) -> dict[str, Any]:
    return page.evaluate(
        """() => {
            const v = gcs.fly.replanView;
            const line = v.lines[0].getLatLngs();
            const strip = document.querySelector('#replanning canvas[data-role=kappa]');
            return {seq: v.drawnSeq, strips: v.strips, points: line.length,
                    first: line.length ? [line[0].lat, line[0].lng] : null,
                    curves: v.curves.length, strip: strip.toDataURL()};
        }"""
    )


def test_real_vehicle_flight_at_three_widths(server: Server) -> None:
    sitl_port = free_port()
    dead_port = free_port()  # nobody answers there
    with gcs_sitl(sitl_port) as sitl_log, guarded_browser(server) as (ctx, guard):
        page = ctx.new_page()
        guard.watch(page)
        errors = PageErrors(page)
        page.set_viewport_size({"width": 1440, "height": 900})
        open_mission_in_fly_view(page, server, "paper_mission")

        # A simulator first; then a connect that is cancelled and one that fails: the
        # simulator stays, and the box holds one error, the latest, in words.
        connect_simulator(page, "pointmass")
        page.wait_for_function("() => gcs.fly.vehicle && gcs.fly.vehicle.spec === 'pointmass'")
        page.locator("#backend-select").select_option("mavlink")
        page.locator("#connection-input").fill(f"udpout:127.0.0.1:{dead_port}")
        page.locator("#btn-connect").click()
        page.locator("#btn-connect-cancel").wait_for(state="visible")
        page.locator("#btn-connect-cancel").click()
        page.wait_for_function(
            "() => document.querySelector('#vehicle-error').textContent.includes('cancelled')"
        )
        assert "Still connected: pointmass" in page.locator("#vehicle-error").inner_text()
        assert server.get("/api/vehicle/status")["spec"] == "pointmass"
        page.locator("#backend-select").select_option("mavlink")
        page.locator("#connection-input").fill(f"udpout:127.0.0.1:{dead_port}")
        page.locator("#btn-connect").click()
        page.wait_for_function(
            "() => document.querySelector('#vehicle-error').textContent"
            ".includes('Could not connect')"
        )
        box = page.locator("#vehicle-error").inner_text()
        assert "Still connected: pointmass" in box and "cancelled" not in box, box
        assert server.get("/api/vehicle/status")["spec"] == "pointmass"

        # The simulated PX4.
        page.locator("#backend-select").select_option("mavlink")
        page.locator("#connection-input").fill(f"udpout:127.0.0.1:{sitl_port}")
        page.locator("#btn-connect").click()
        page.wait_for_function(
            "() => gcs.fly.vehicle && gcs.fly.vehicle.connected"
            " && gcs.fly.vehicle.backend === 'mavlink'"
        )
        page.wait_for_function("() => gcs.fly.vehicle.state && gcs.fly.vehicle.state.latitude_deg")
        # A connect that works clears the error (on the page's next vehicle update).
        page.locator("#vehicle-error").wait_for(state="hidden")
        # The button is relabelled on the page's next vehicle update, not at the connect.
        page.wait_for_function(
            "() => document.querySelector('#btn-start').textContent.includes('real')"
        )

        # The confirmation: join distance, altitude change, battery, link, link loss.
        # Laps enough that the flight is still in the air when the test aborts it, however
        # slowly a loaded machine takes the steps before (one lap is 108 s in real time).
        page.locator("#laps-input").fill("10")
        page.locator("#btn-start").click()
        dialog = page.locator(".dialog")
        dialog.wait_for()
        facts = {
            key: dialog.locator(f"dd[data-fact={key}]").inner_text()
            for key in ("join", "altitude", "battery", "link", "failsafe")
        }
        assert facts["join"].endswith("to item 0 (loiter)") and " m " in facts["join"], facts
        assert "descends" in facts["altitude"] and "m AMSL" in facts["altitude"], facts
        assert facts["battery"].endswith("%"), facts
        assert "msg/s" in facts["link"] and "loss" in facts["link"], facts
        assert facts["failsafe"], facts
        page.screenshot(path=artifact("fly-confirm-1440.png"))
        dialog.locator("input[type=checkbox]").check()
        dialog.locator("button[data-value=true]").click()
        wait_state(page, "flying")
        page.wait_for_function("() => gcs.fly.replanView.drawnSeq > 2")

        # At each width: every flight control visible and uncovered, the replanning live.
        for width in WIDTHS:
            page.set_viewport_size({"width": width, "height": 900})
            page.wait_for_timeout(400)  # the layout settles (drawers, resize observers)
            assert not controls_clear(page, CONTROLS), controls_clear(page, CONTROLS)
            if width < 1100:
                toggles = ("#btn-drawer-left", "#btn-drawer-right")
                assert not controls_clear(page, toggles), controls_clear(page, toggles)
            before = latest_replan(page)

            def replanned(before: dict[str, Any] = before) -> bool:
                now = latest_replan(page)
                return (
                    now["seq"] >= before["seq"] + 3
                    and now["points"] >= 2
                    and now["first"] != before["first"]
                )

            wait_until(replanned, DEADLINE_MS / 1e3, "the latest replan to move on the map")
            if width >= 1100:
                # The strip is on screen here (in a drawer below 1100 px).
                wait_until(
                    lambda b=before: latest_replan(page)["strip"] != b["strip"],
                    DEADLINE_MS / 1e3,
                    "the curvature strip to change",
                )
            assert page.locator("path.replan-latest").count() == 1
            page.screenshot(path=artifact(f"fly-real-{width}.png"))
        page.set_viewport_size({"width": 800, "height": 900})
        page.locator("#btn-drawer-right").click()
        page.wait_for_timeout(300)
        assert page.locator("#replanning").is_visible()
        assert not controls_clear(page, CONTROLS), "a drawer never covers the flight controls"
        page.screenshot(path=artifact("fly-real-800-drawer.png"))
        page.locator("#drawer-scrim").click(position={"x": 20, "y": 300})
        page.set_viewport_size({"width": 1440, "height": 900})

        # H holds (a loiter where the aircraft is); Resume asks, on a real aircraft.
        page.locator("#map").click(position={"x": 5, "y": 300})  # focus on the page
        page.keyboard.press("h")
        wait_state(page, "paused")
        flight_id = page.evaluate("() => gcs.fly.flight.id")
        assert server.get(f"/api/flights/{flight_id}")["state"] == "paused"
        page.locator("#btn-resume").click()
        page.locator(".dialog button[data-value=true]").click()
        wait_state(page, "flying")

        # From the Plan view too: the controls stay while the flight is in the air.
        page.locator("a[data-tab=plan]").click()
        page.wait_for_function("() => document.body.dataset.view === 'plan'")
        assert not controls_clear(page, CONTROLS), controls_clear(page, CONTROLS)
        page.keyboard.press("Shift+A")

        try:
            wait_until(
                lambda: flight_state(page) in ("aborting", "aborted"),
                DEADLINE_MS / 1e3,
                "the page to show the abort",
            )
        except AssertionError as exc:  # say how the flight stood instead
            record = server.get(f"/api/flights/{flight_id}")
            shown = page.locator("#flight-error").inner_text()
            raise AssertionError(
                f"{exc}: the page says {flight_state(page)!r} ({shown!r}), "
                f"the server {record['state']!r} ({record.get('error')!r})"
            ) from None
        # Until the flight is filed, then its state must be aborted: any other end fails
        # at once, with the record's own reason, instead of waiting out the deadline.
        try:
            record = wait_until(
                lambda: (
                    (r := server.get(f"/api/flights/{flight_id}"))["state"] in ENDED_FLIGHT_STATES
                    and r
                ),
                DEADLINE_MS / 1e3,
                "the flight to be filed",
            )
        except AssertionError as exc:  # where the flight stands, and what the simulator said
            live = server.client.get("/api/flights/current").text[:1500]
            raise AssertionError(
                f"{exc}: record {server.get(f'/api/flights/{flight_id}')!r}, live {live}, "
                f"simulator log {sitl_log()!r}"
            ) from None
        assert record["state"] == "aborted", (record, sitl_log())
        page.locator("a[data-tab=fly]").click()
        page.wait_for_function("() => gcs.fly.flight && gcs.fly.flight.state === 'aborted'")
        page.locator(".gcs-icon.aircraft.ended").wait_for()
        assert page.locator("#instruments.ended").count() == 1
        assert page.locator("#live-grid dd[data-field=leg]").inner_text() != "—"
        page.screenshot(path=artifact("fly-real-ended.png"))
        page.close()
        # The connect to nobody is answered 502 (the vehicle did not answer), by design.
        errors.errors = [e for e in errors.errors if "502: POST" not in e or "/connect" not in e]
        errors.assert_clean()
