"""What an operator types is what is kept, and no tab loses another's save, in real
headless Chromium against `gcs serve`: a stale tab that renames a mission still meets
the other tab's save, a comma is a decimal point, and an absurd home altitude is refused
by the server without freezing the page.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import Page

from tests.support.browser import (
    EXAMPLES_DIR,
    HostGuard,
    PageErrors,
    Server,
    draft_of,
    gcs_serve,
    guarded_browser,
)
from tests.support.server import mission_body

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve("--vehicle", "pointmass", "--no-3d") as s:
        yield s


@pytest.fixture(scope="module")
def context(server: Server) -> Iterator[tuple[Any, HostGuard]]:
    with guarded_browser(server) as ctx:
        yield ctx


def _mission(server: Server, name: str) -> int:
    body = mission_body(EXAMPLES_DIR / "paper_mission.plan") | {"name": name}
    created = server.client.post("/api/missions", json=body)
    assert created.status_code == 201, created.text
    return int(created.json()["id"])


def _open(context: tuple[Any, HostGuard], server: Server, mission_id: int) -> Page:
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    page.goto(f"{server.url}/#plan&mission={mission_id}")
    page.wait_for_selector("body.ready")
    page.wait_for_function("(id) => gcs.draft.id === id", arg=mission_id)
    return page


def _set_item(page: Page, index: int, field: str, value: str) -> None:
    page.locator(f"#item-list li[data-index='{index}']").click()
    box = page.locator(f"#inspector input[name={field}]")
    box.click()
    box.press("Control+A")
    box.type(value)  # typed key by key, as an operator does
    box.press("Tab")


def test_a_stale_tab_that_renames_still_meets_the_other_save(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    """Tab A opened revision 1; another tab saved revision 2 since. A renames the mission
    from the list and saves its own edit: it must be asked ("Changed elsewhere"), not
    write over revision 2. The rename took the newest revision as A's, and A's save
    passed the check and undid the other tab's edit."""
    mid = _mission(server, "stale rename")
    page = _open(context, server, mid)
    errors = PageErrors(page)
    other = server.get(f"/api/missions/{mid}")
    other["mission"]["items"][3]["altitude_m"] = 51.0
    saved = server.client.put(
        f"/api/missions/{mid}", json=other["mission"], params={"expected_revision": 1}
    )
    assert saved.status_code == 200, saved.text
    _set_item(page, 1, "altitude_m", "52")
    page.locator(f"#mission-list li[data-id='{mid}'] button[data-action='rename']").click()
    page.locator(".dialog-input").fill("renamed")
    page.keyboard.press("Enter")
    page.wait_for_function("() => gcs.draft.mission.name === 'renamed'")
    page.locator("#btn-save").click()
    dialog = page.locator(".overlay .dialog")
    dialog.wait_for()
    assert "Changed elsewhere" in dialog.inner_text()
    dialog.locator("button", has_text="Cancel").click()
    stored = server.get(f"/api/missions/{mid}")["mission"]
    assert stored["items"][3]["altitude_m"] == 51.0  # the other tab's save, kept
    assert stored["name"] == "renamed"
    errors.assert_clean()
    page.close()


def test_a_comma_is_a_decimal_point(context: tuple[Any, HostGuard], server: Server) -> None:
    """Chromium's number input drops a comma as it is typed: "12,5" was kept as 125."""
    page = _open(context, server, _mission(server, "comma"))
    errors = PageErrors(page)
    _set_item(page, 1, "altitude_m", "52,5")
    assert draft_of(page)["mission"]["items"][1]["altitude_m"] == 52.5
    cruise = page.locator("input[name=cruise_airspeed_m_s]")
    cruise.click()
    cruise.press("Control+A")
    cruise.type("14,5")
    cruise.press("Tab")
    assert draft_of(page)["mission"]["settings"]["cruise_airspeed_m_s"] == 14.5
    errors.assert_clean()
    page.close()


def test_an_absurd_home_altitude_is_refused_and_the_page_answers(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    """A home 1e13 m high put the map grid's corners where adding a step no longer
    changes the number, and the page froze for good. Now the grid draws nothing there,
    and the server's refusal is shown."""
    page = _open(context, server, _mission(server, "high home"))
    page.locator("details.advanced summary").click()
    page.locator("input[name=home_altitude_amsl_m]").fill("1e13")
    page.locator("input[name=home_altitude_amsl_m]").press("Tab")
    page.wait_for_function(
        "() => gcs.preview.error && /altitude/.test(gcs.preview.error.message)", timeout=20_000
    )
    assert page.evaluate("() => gcs.draft.mission.home.altitude_amsl_m") == 1e13
    page.close()


def test_a_saved_example_loses_its_badge_in_the_title_too(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    """The title was drawn on the save, before the list knew the mission was no longer
    the server's example: it kept "example" until something else redrew it."""
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    page.goto(server.url + "/#plan")
    page.wait_for_selector("body.ready")
    page.locator(".mission-row[data-name='paper_mission_wind8']").click()
    page.wait_for_function("() => gcs.draft.mission.name === 'paper_mission_wind8'")
    assert page.locator("#mission-title .example-badge").count() == 1
    altitude_m = draft_of(page)["mission"]["items"][1]["altitude_m"]
    _set_item(page, 1, "altitude_m", f"{altitude_m + 0.5:g}")
    page.locator("#btn-save").click()
    page.wait_for_function("() => !gcs.draft.dirty")
    page.wait_for_function("() => !document.querySelector('#mission-title .example-badge')")
    page.close()
