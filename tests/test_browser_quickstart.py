"""docs/quickstart.md, walked in real headless Chromium: open the page, open an example,
fly it on the simulator, see it in History. The screenshots of that page are this walk's
(``test-artifacts/quickstart/``; ``GCS_QUICKSTART_SHOTS=docs/img/quickstart`` writes
them where the page shows them)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support.browser import (
    PageErrors,
    Server,
    artifact,
    connect_simulator,
    gcs_serve,
    guarded_browser,
)
from tests.support.wait import wait_until

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(900)]


def _shots() -> Path:
    target = os.environ.get("GCS_QUICKSTART_SHOTS")
    folder = Path(target) if target else artifact("quickstart")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve("--vehicle", "pointmass", "--no-3d") as s:
        yield s


def test_from_zero_to_a_flight_in_the_browser(server: Server) -> None:
    shots = _shots()
    with guarded_browser(server) as (ctx, guard):
        page: Any = ctx.new_page()
        guard.watch(page)
        errors = PageErrors(page)
        # 1. The page, with the bundled examples in the mission list.
        page.goto(server.url + "/#plan")
        page.wait_for_selector("body.ready")
        page.locator(".mission-row[data-name='paper_mission']").wait_for()
        page.screenshot(path=str(shots / "1-missions.png"))
        # 2. An example opened: its items and the path the aircraft will fly.
        page.locator(".mission-row[data-name='paper_mission']").click()
        page.wait_for_function("() => gcs.draft.mission.name === 'paper_mission'")
        # The preview of this mission (not the one shown before it) is drawn.
        page.wait_for_function(
            "() => { const p = gcs.preview; return p.result && !p.inflight && !p.pending"
            " && p.result.report && p.result.report.mission === 'paper_mission'; }"
        )
        page.wait_for_timeout(500)  # the map draws it on the next frames
        page.screenshot(path=str(shots / "2-plan.png"))
        # 3. The fly view: the point-mass simulator, ten times real time, two laps.
        page.locator("a[data-tab=fly]").click()
        page.wait_for_function("() => document.body.dataset.view === 'fly'")
        connect_simulator(page, "pointmass")
        page.locator("#speed-select").select_option("10")
        page.locator("#laps-input").fill("2")
        page.locator("#btn-start").click()
        page.wait_for_function(
            "() => document.querySelector('#flight-pill').dataset.state === 'flying'"
        )
        page.locator(".gcs-icon.aircraft").wait_for()
        flight = wait_until(
            lambda: (f := server.get("/api/flights/current")) and f.get("live") and f,
            120.0,
            "the flight's progress",
        )

        def flown_s() -> float:
            live = server.get(f"/api/flights/{flight['id']}").get("live") or {}
            return float(live.get("t_s") or 0.0)

        wait_until(lambda: flown_s() > 30.0, 300.0, "30 s of flight")
        page.screenshot(path=str(shots / "3-fly.png"))
        # 4. The flight ends and is in History with its figures.
        page.wait_for_function(
            "() => ['completed', 'aborted'].includes("
            "document.querySelector('#flight-pill').dataset.state)",
            timeout=600_000,
        )
        page.locator("a[data-tab=history]").click()
        row = page.locator(f"#flights-table tr[data-id='{flight['id']}']")
        row.wait_for()
        row.click()
        page.locator("#flight-detail dl.metrics").wait_for()
        page.screenshot(path=str(shots / "4-history.png"))
        assert "RMSE position" in page.locator("#flight-detail").inner_text()
        assert not errors.errors, errors.errors
    for name in ("1-missions", "2-plan", "3-fly", "4-history"):
        assert (shots / f"{name}.png").stat().st_size > 10_000
