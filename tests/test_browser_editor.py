"""The mission editor in real headless Chromium against `gcs serve`.

The paper's racetrack is built by mouse clicks and keys, its flyable path appears, it is
saved, survives a reload, and goes out as `.plan` and back in unchanged. A malformed
file gives a readable error and changes nothing. Editing (drag, insert, delete, loiter
and back, radius, direction, undo/redo, unsaved-changes guard) and the preview's
latency and violation colouring are measured in the page. Every request of the page is
checked to go to the server only. Screenshots go to ``test-artifacts/``.
"""

from __future__ import annotations

import json
import statistics
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import Page, Route

from gcs.core.geodesy import enu_from_geodetic, geodetic_from_enu
from gcs.mission import Home, load_mission
from tests.support.browser import (
    EXAMPLES_DIR,
    HostGuard,
    PageErrors,
    Server,
    artifact,
    draft_of,
    drop_file,
    gcs_serve,
    guarded_browser,
    map_point,
    mission_equal,
    write_json,
)
from tests.support.server import DATA

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]

PAPER = load_mission(EXAMPLES_DIR / "paper_mission.plan")


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve("--vehicle", "pointmass", "--no-3d") as s:
        yield s


@pytest.fixture(scope="module")
def context(server: Server) -> Iterator[tuple[Any, HostGuard]]:
    with guarded_browser(server) as ctx:
        yield ctx


@pytest.fixture
def page(context: tuple[Any, HostGuard], server: Server) -> Iterator[Page]:
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    errors = PageErrors(page)
    page.goto(server.url + "/#plan")
    page.wait_for_selector("body.ready")
    yield page
    page.close()
    guard.assert_clean()
    errors.assert_clean()


def wait_preview(page: Page, after_seq: int = 0) -> dict[str, Any]:
    """Wait until the preview has drawn an edit newer than ``after_seq``; its verdict."""
    page.wait_for_function(
        "(seq) => gcs.preview.drawnSeq > seq && !gcs.preview.inflight"
        " && gcs.preview.drawnSeq === gcs.preview.seq",
        arg=after_seq,
    )
    return page.evaluate(
        "() => ({seq: gcs.preview.drawnSeq, error: gcs.preview.error && gcs.preview.error.message,"
        " report: gcs.preview.result && gcs.preview.result.report,"
        " violations: gcs.preview.result && gcs.preview.result.violations})"
    )


def preview_seq(page: Page) -> int:
    return page.evaluate("() => gcs.preview.seq")


def open_example(page: Page, name: str) -> None:
    page.locator(f".mission-row[data-name='{name}']").click()
    page.wait_for_function("(n) => gcs.draft.mission.name === n", arg=name)
    wait_preview(page)


def enu_of(home: Home, item: dict[str, Any]) -> tuple[float, float]:
    e, n, _ = enu_from_geodetic(home, item["latitude_deg"], item["longitude_deg"], 0.0)
    return float(e), float(n)


def set_field(page: Page, selector: str, value: str) -> None:
    field = page.locator(selector)
    field.fill(value)
    field.press("Tab")  # commits the edit ("change"), as leaving the field does


# ----------------------------------------------------------------------------- tests
def test_paper_mission_built_by_clicks_saved_reloaded_exported_and_imported(
    page: Page, server: Server, tmp_path: Path
) -> None:
    home = PAPER.home
    page.locator("#btn-new").click()
    page.wait_for_function("() => gcs.draft.items.length === 0 && gcs.draft.id === null")
    set_field(page, "input[name=name]", "racetrack by clicks")
    page.locator("details.advanced summary").click()
    set_field(page, "input[name=home_latitude_deg]", str(home.latitude_deg))
    set_field(page, "input[name=home_longitude_deg]", str(home.longitude_deg))
    set_field(page, "input[name=home_altitude_amsl_m]", str(home.altitude_amsl_m))
    page.locator("details.advanced summary").click()
    # Look at where the racetrack goes (the operator would pan there).
    page.evaluate(
        "([lat, lon]) => gcs.map.setView([lat, lon], 17, {animate: false})", [40.5931, -73.9990]
    )

    for index, item in enumerate(PAPER.items):
        x, y = map_point(page, item.latitude_deg, item.longitude_deg)
        page.mouse.click(x, y)
        page.wait_for_function("(n) => gcs.draft.items.length === n", arg=index + 1)
        if item.kind == "loiter":
            page.keyboard.press("l")
            page.wait_for_function("(i) => gcs.draft.items[i].kind === 'loiter'", arg=index)
            set_field(page, "#inspector input[name=radius_m]", f"{item.radius_m:g}")
            assert item.clockwise, "the paper's loiters are clockwise"
            assert (
                page.locator("#inspector [aria-label=clockwise] .active")
                .inner_text()
                .endswith("Clockwise")
            )
    page.locator("#loop-select").select_option("0")
    verdict = wait_preview(page, 0)

    drawn = draft_of(page)["mission"]
    assert [it["kind"] for it in drawn["items"]] == [it.kind for it in PAPER.items]
    for ours, theirs in zip(drawn["items"], PAPER.items, strict=True):
        e0, n0 = enu_of(home, ours)
        e1, n1 = enu_of(
            home, {"latitude_deg": theirs.latitude_deg, "longitude_deg": theirs.longitude_deg}
        )
        assert abs(e0 - e1) < 2.0 and abs(n0 - n1) < 2.0, "a click lands within a pixel or two"
        assert ours["altitude_m"] == 50
        if theirs.kind == "loiter":
            assert ours["radius_m"] == 45 and ours["clockwise"] is True
    assert drawn["settings"]["loop_to"] == 0

    # The flyable path: drawn, flyable, about the paper mission's length.
    assert verdict["error"] is None and verdict["violations"] == []
    expected = server.client.get("/api/missions/2/preview?samples=false").json()["report"]
    assert verdict["report"]["length_m"] == pytest.approx(expected["length_m"], rel=0.02)
    assert page.locator("#feasibility [data-verdict=ok]").is_visible()
    assert page.locator("path.path-ok").count() >= 1
    assert page.locator("#feasibility table.legs tbody tr").count() == 4
    page.screenshot(path=artifact("editor.png"))

    # Saved, reloaded: still there.
    page.locator("#btn-save").click()
    page.wait_for_function("() => gcs.draft.id !== null && !gcs.draft.dirty")
    saved = draft_of(page)
    stored = server.get(f"/api/missions/{saved['id']}")
    assert not mission_equal(stored["mission"], saved["mission"])
    page.reload()
    page.wait_for_selector("body.ready")
    wait_preview(page)
    again = draft_of(page)
    assert again["id"] == saved["id"] and not again["dirty"]
    assert not mission_equal(again["mission"], saved["mission"])

    # Exported as .plan, imported back: unchanged.
    with page.expect_download() as download:
        page.locator("#btn-export").click()
        page.locator("#export-menu button[data-format=plan]").click()
    plan_path = tmp_path / download.value.suggested_filename
    download.value.save_as(plan_path)
    assert plan_path.suffix == ".plan"
    plan = json.loads(plan_path.read_text())
    assert plan["fileType"] == "Plan" and len(plan["mission"]["items"]) == 10  # + DO_JUMP
    page.locator("#import-input").set_input_files(str(plan_path))
    page.wait_for_function("(id) => gcs.draft.id !== null && gcs.draft.id !== id", arg=saved["id"])
    imported = draft_of(page)
    assert not imported["dirty"]
    assert mission_equal(imported["mission"], saved["mission"]) == []
    page.locator(f".mission-row.current[data-id='{imported['id']}']").wait_for()


def test_malformed_plan_gives_a_readable_error_and_changes_nothing(
    page: Page, server: Server
) -> None:
    open_example(page, "paper_mission")
    before_list = server.get("/api/missions")
    before = draft_of(page)
    plan = json.loads((EXAMPLES_DIR / "paper_mission.plan").read_text())
    plan["mission"]["items"][2]["params"][4] = 200.0  # a latitude of 200 degrees
    page.locator("#import-input").set_input_files(
        files=[
            {
                "name": "broken.plan",
                "mimeType": "application/json",
                "buffer": json.dumps(plan).encode(),
            }
        ]
    )
    error = page.locator("#library-error")
    error.wait_for(state="visible")
    text = error.inner_text()
    assert "Could not import broken.plan" in text
    assert "item 2 (waypoint)" in text and "latitude_deg 200" in text and "[-90, 90]" in text
    page.screenshot(path=artifact("import-error.png"))

    # Not JSON at all, dropped on the page: the same kind of message.
    drop_file(page, "#map", "truncated.plan", '{"fileType": "Plan", "mission": {"items": [')
    page.wait_for_function(
        "() => document.querySelector('#library-error').innerText.includes('not valid JSON')"
    )
    assert server.get("/api/missions") == before_list
    after = draft_of(page)
    assert after == before


def test_a_plan_too_steep_to_fly_opens_as_a_draft_to_fix_and_save(
    page: Page, server: Server
) -> None:
    open_example(page, "paper_mission")
    before_list = server.get("/api/missions")
    # Mission Planner's file climbs 20 m into its loiter over 160 m: 7.9 deg, past 7.
    text = (DATA / "mission_planner.waypoints").read_text()
    drop_file(page, "#map", "steep.waypoints", text)
    page.wait_for_function("() => gcs.draft.mission.name === 'steep'")
    draft = draft_of(page)
    assert draft["id"] is None and draft["dirty"]  # not stored
    assert server.get("/api/missions") == before_list
    error = page.locator("#library-error")
    error.wait_for(state="visible")
    assert "steep.waypoints cannot be flown as written: opened as a draft" in error.inner_text()
    assert "steeper than max_climb_deg 7 deg" in error.inner_text()
    # The editor marks the item, and the preview says why.
    verdict = wait_preview(page)
    assert verdict["error"] and "steeper than max_climb_deg" in verdict["error"]
    assert page.locator("#item-list li.bad[data-index='3']").count() == 1

    # Brought down to the waypoint before it, it plans, and Save stores it.
    page.locator("#item-list li[data-index='3']").click()
    before_it = draft["mission"]["items"][2]["altitude_m"]
    set_field(page, "#inspector input[name=altitude_m]", f"{before_it:g}")
    verdict = wait_preview(page)
    assert not verdict["error"], verdict
    page.locator("#btn-save").click()
    page.wait_for_function("() => gcs.draft.id !== null && !gcs.draft.dirty")
    stored = server.get(f"/api/missions/{draft_of(page)['id']}")
    assert stored["name"] == "steep" and stored["mission"]["items"][3]["altitude_m"] == before_it


def test_dropped_waypoints_file_is_imported_and_opened(page: Page, server: Server) -> None:
    text = (EXAMPLES_DIR / "simple.waypoints").read_text()
    count = len(server.get("/api/missions"))
    drop_file(page, "#map", "dropped.waypoints", text)
    page.wait_for_function("() => gcs.draft.mission.name === 'dropped'")
    assert len(server.get("/api/missions")) == count + 1
    kinds = [it["kind"] for it in draft_of(page)["mission"]["items"]]
    assert kinds == ["loiter", "waypoint", "waypoint", "waypoint", "loiter"]
    wait_preview(page)


def test_missions_renamed_and_deleted_from_the_list(page: Page, server: Server) -> None:
    open_example(page, "simple")
    mission_id = draft_of(page)["id"]
    page.locator(f".mission-row[data-id='{mission_id}'] button[data-action=rename]").click()
    page.locator(".dialog input").fill("simple, renamed")
    page.locator(".dialog button[data-value=true]").click()
    page.locator(f".mission-row[data-id='{mission_id}'][data-name='simple, renamed']").wait_for()
    stored = server.get(f"/api/missions/{mission_id}")
    assert stored["name"] == "simple, renamed" and stored["revision"] == 2
    assert draft_of(page)["mission"]["name"] == "simple, renamed" and not draft_of(page)["dirty"]

    page.locator(f".mission-row[data-id='{mission_id}'] button[data-action=delete]").click()
    page.locator(".dialog button[data-value=true]").click()
    page.locator(f".mission-row[data-id='{mission_id}']").wait_for(state="detached")
    assert mission_id not in [m["id"] for m in server.get("/api/missions")]
    # What was open stays on screen as an unsaved mission; Save stores it again.
    after = draft_of(page)
    assert after["id"] is None and after["dirty"] and after["mission"]["name"] == "simple, renamed"
    page.locator("#btn-save").click()
    page.wait_for_function("() => gcs.draft.id !== null && !gcs.draft.dirty")
    assert draft_of(page)["id"] in [m["id"] for m in server.get("/api/missions")]


def test_editing_by_mouse_and_keyboard_with_undo_and_unsaved_guard(
    page: Page, server: Server
) -> None:
    open_example(page, "paper_mission")
    original = draft_of(page)["mission"]
    n = len(original["items"])

    # Drag waypoint 2 by 40 px: it moves, the path is replanned.
    seq = preview_seq(page)
    wp = original["items"][2]
    x, y = map_point(page, wp["latitude_deg"], wp["longitude_deg"])
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 9):
        page.mouse.move(x + 5 * k, y - 2 * k)
    page.mouse.up()
    wait_preview(page, seq)
    moved = draft_of(page)["mission"]["items"][2]
    assert (
        moved["longitude_deg"] > wp["longitude_deg"] and moved["latitude_deg"] > wp["latitude_deg"]
    )

    # Insert between 3 and 4 with the "+" handle; delete it again with the Delete key.
    page.locator(".gcs-icon.insert[title='Insert a waypoint between 3 and 4']").click()
    page.wait_for_function("(n) => gcs.draft.items.length === n + 1", arg=n)
    assert draft_of(page)["selected"] == 4
    page.keyboard.press("Delete")
    page.wait_for_function("(n) => gcs.draft.items.length === n", arg=n)

    # Waypoint 1 into a loiter and back.
    page.locator("#item-list li[data-index='1']").click()
    page.keyboard.press("l")
    page.wait_for_function("() => gcs.draft.items[1].kind === 'loiter'")
    page.locator("#inspector button[data-value=waypoint]").click()
    page.wait_for_function("() => gcs.draft.items[1].kind === 'waypoint'")

    # Loiter 0: drag its radius handle outwards, reverse it with its arrow.
    loiter = original["items"][0]
    page.locator("#item-list li[data-index='0']").click()
    handle = page.locator(".gcs-icon.radius-handle").first
    box = handle.bounding_box()
    hx, hy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(hx, hy)
    page.mouse.down()
    for k in range(1, 6):
        page.mouse.move(hx + 4 * k, hy)
    page.mouse.up()
    radius = draft_of(page)["mission"]["items"][0]["radius_m"]
    assert radius > loiter["radius_m"] + 10
    page.locator(".gcs-icon.loiter-arrow").first.click()
    page.wait_for_function("() => gcs.draft.items[0].clockwise === false")
    seq = preview_seq(page)
    verdict = wait_preview(page, seq - 1)
    assert verdict["report"]["legs"][0]["clockwise"] is False

    # Altitude of one item from the inspector.
    page.locator("#item-list li[data-index='3']").click()
    set_field(page, "#inspector input[name=altitude_m]", "70")
    page.wait_for_function("() => gcs.draft.items[3].altitude_m === 70")

    # Undo everything, step by step; redo one step.
    steps = page.evaluate("() => gcs.draft.undoStack.length")
    assert steps >= 8
    for _ in range(steps):
        page.keyboard.press("Control+z")
    assert mission_equal(draft_of(page)["mission"], original) == []
    assert not draft_of(page)["dirty"]
    page.keyboard.press("Control+Shift+z")
    assert draft_of(page)["mission"]["items"][2] == moved

    # Unsaved changes: opening another mission asks; cancel keeps everything.
    page.locator(".mission-row[data-name='figure_eight']").click()
    dialog = page.locator(".dialog")
    dialog.wait_for()
    assert "not saved" in dialog.inner_text()
    dialog.locator("button[data-value=cancel]").click()
    assert draft_of(page)["mission"]["name"] == "paper_mission" and draft_of(page)["dirty"]
    # Leaving the page asks the browser's own question.
    with page.expect_event("dialog") as asked:
        page.close(run_before_unload=True)
    assert asked.value.type == "beforeunload"
    asked.value.dismiss()  # stay on the page
    assert server.get("/api/missions/2")["revision"] == 1, "nothing was saved"


def test_preview_follows_edits_and_drags_and_shows_violations(page: Page, server: Server) -> None:
    open_example(page, "paper_mission")
    # Discrete edits (altitude of one waypoint): edit -> path drawn, measured in the page.
    page.locator("#item-list li[data-index='2']").click()
    page.evaluate("() => { gcs.preview.latencies.length = 0; }")
    for k in range(12):
        seq = preview_seq(page)
        set_field(page, "#inspector input[name=altitude_m]", str(51 + k % 3))
        wait_preview(page, seq)
        page.wait_for_timeout(30)
    lat = page.evaluate("() => gcs.preview.latencies.filter(x => !x.live)")
    edits = [x["ms"] for x in lat]
    assert len(edits) >= 8
    median = statistics.median(edits)
    figures = {
        "edits": len(edits),
        "median_ms": round(median, 1),
        "max_ms": round(max(edits), 1),
        "median_plan_ms": round(statistics.median(x["plan_ms"] for x in lat), 1),
        "median_request_ms": round(statistics.median(x["request_ms"] for x in lat), 1),
        "median_draw_ms": round(statistics.median(x["draw_ms"] for x in lat), 1),
        "median_page_ms": round(statistics.median(x["ms"] - x["request_ms"] for x in lat), 1),
    }

    # A drag: many edits while the mouse moves, throttled to one plan in flight.
    page.evaluate("() => { gcs.preview.latencies.length = 0; }")
    wp = draft_of(page)["mission"]["items"][3]
    x, y = map_point(page, wp["latitude_deg"], wp["longitude_deg"])
    page.mouse.move(x, y)
    page.mouse.down()
    # At every moment of the drag, what is on the map for the newest draft is either the
    # planner's path of it or a provisional line marked as such (the planner's older
    # path greyed behind it).
    shown = """() => {
        const p = gcs.preview;
        if (p.drawnSeq >= p.liveSeq) return 'planned';
        const line = document.querySelector('#map .path-provisional');
        const note = document.querySelector('#map .provisional-note');
        const greyed = gcs.map.getPane('pathPane').classList.contains('behind');
        return line && note && getComputedStyle(note).display !== 'none' && greyed
            ? 'provisional' : 'neither';
    }"""
    seen = set()
    for k in range(1, 31):
        page.mouse.move(x + k, y + 2 * k)
        page.wait_for_timeout(16)
        seen.add(page.evaluate(shown))
    page.mouse.up()
    wait_preview(page)
    assert "neither" not in seen and "provisional" in seen, seen
    assert page.evaluate("() => gcs.preview.provisionalDraws.length") > 0
    # The planner's path of the final draft replaces the provisional line.
    assert page.locator("#map .path-provisional").count() == 0
    assert not page.locator("#map .provisional-note").is_visible()
    assert not page.evaluate("() => gcs.map.getPane('pathPane').classList.contains('behind')")
    drag = page.evaluate("() => gcs.preview.latencies.map(x => x.ms)")
    figures["drag_moves"] = 30
    figures["drag_paths_drawn"] = len(drag)
    # Edit -> path on screen is the debounce, the request (the server plans, most of it)
    # and the drawing (the goal is 200 ms). The figures are written for whoever looks;
    # how fast is not this test's to hold on a shared machine (`gcs bench server` times
    # the server's share), that every edit and the drag end in a drawn path is.
    write_json("preview-latency.json", figures)
    assert len(drag) >= 1 and all(ms > 0 for ms in (*edits, *drag)), figures

    # A sharp zigzag: waypoint 2 pulled across the leg makes a turn no Bixler can fly.
    page.keyboard.press("Control+z")
    wait_preview(page)
    items = draft_of(page)["mission"]["items"]
    a, b = items[1], items[3]
    x1, y1 = map_point(page, a["latitude_deg"], a["longitude_deg"])
    x3, y3 = map_point(page, b["latitude_deg"], b["longitude_deg"])
    x2, y2 = map_point(page, items[2]["latitude_deg"], items[2]["longitude_deg"])
    page.mouse.move(x2, y2)
    page.mouse.down()
    page.mouse.move((x1 + x3) / 2 + 20, (y1 + y3) / 2 + 60, steps=6)
    page.mouse.up()
    verdict = wait_preview(page)
    assert verdict["violations"], verdict
    bad_legs = {v["leg"] for v in verdict["violations"]}
    assert page.locator("#feasibility [data-verdict=bad]").is_visible()
    assert page.locator("path.path-over").count() >= 1
    assert page.locator(".gcs-icon.violation-mark").count() == len(bad_legs)
    rows = page.locator("#feasibility table.legs tr.bad-detail")
    assert rows.count() == len(bad_legs)
    assert "κ" in rows.first.inner_text() or "bank" in rows.first.inner_text()
    page.screenshot(path=artifact("editor-violation.png"))

    # An item the validator refuses: a loiter radius below the bank limit's minimum.
    page.locator("#item-list li[data-index='0']").click()
    set_field(page, "#inspector input[name=radius_m]", "10")
    verdict = wait_preview(page)
    assert verdict["error"] and "radius_m 10" in verdict["error"]
    problems = page.locator("#feasibility .problems li")
    assert "item 0 (loiter)" in problems.first.inner_text()
    assert page.locator("#item-list li.bad[data-index='0']").count() == 1


def test_the_wind_planned_for_tightens_the_turns_and_refuses_the_papers_loiters(
    page: Page,
) -> None:
    open_example(page, "paper_mission")
    derived = page.locator("#bank-derived")
    assert "loiters r ≥ 28.5 m" in derived.inner_text()  # 14^2 / (g tan 35 deg)
    seq = preview_seq(page)
    set_field(page, "#settings-form input[name=plan_wind_m_s]", "3")
    verdict = wait_preview(page, seq)
    # 17 m/s over the ground downwind: the 45 m loiters still fly, banked 33 deg.
    assert "loiters r ≥ 42.1 m in 3.0 m/s of wind" in derived.inner_text()
    assert not verdict["error"] and not verdict["violations"], verdict
    assert verdict["report"]["legs"][0]["max_bank_deg"] == pytest.approx(33.2, abs=0.1)
    seq = preview_seq(page)
    set_field(page, "#settings-form input[name=plan_wind_m_s]", "8")
    verdict = wait_preview(page, seq)
    assert "loiters r ≥ 70.5 m in 8.0 m/s of wind" in derived.inner_text()
    assert verdict["error"] and "70.5 m" in verdict["error"], verdict
    assert page.locator("#item-list li.bad[data-index='0']").count() == 1
    assert page.evaluate("() => gcs.draft.mission.settings.plan_wind_m_s") == 8


def png(width: int, height: int, rgb: tuple[int, int, int]) -> bytes:
    """A plain-colour PNG (a stand-in map tile)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    row = b"\x00" + bytes(rgb) * width
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(row * height))
        + chunk(b"IEND", b"")
    )


def test_map_tiles_are_optional_and_a_missing_tile_is_no_error(page: Page) -> None:
    # A tile source on the server's origin (as a caching proxy would be), half of whose
    # tiles are missing: those are left blank, the grid shows through, nothing fails.
    tile = png(256, 256, (214, 226, 205))
    served: list[str] = []
    missing: list[str] = []

    def tiles(route: Route) -> None:
        x = int(route.request.url.rsplit("/", 2)[-2])
        if x % 2:
            missing.append(route.request.url)
            route.fulfill(status=404, body="no such tile")
        else:
            served.append(route.request.url)
            route.fulfill(status=200, body=tile, content_type="image/png")

    page.route("**/api/test-tiles/**", tiles)
    assert page.locator("#map.has-tiles").count() == 0, "no tiles unless configured"
    assert page.locator("#map .leaflet-tile-container img").count() == 0
    page.locator("#btn-tiles").click()
    page.locator(".dialog input.dialog-input").first.fill("/api/test-tiles/{z}/{x}/{y}.png")
    assert page.locator(".dialog input[value=custom]").is_checked(), "typing picks the template"
    page.locator(".dialog button[data-value=save]").click()
    page.wait_for_function("() => gcs.mapView.tileErrors > 0")
    page.wait_for_function(
        "() => document.querySelectorAll('#map img.leaflet-tile-loaded').length > 2"
    )
    assert served and missing
    assert page.locator("#map canvas.leaflet-tile").count() > 0, "the grid is still drawn"
    page.locator("#btn-tiles").click()
    page.locator(".dialog input[value=none]").check()
    page.locator(".dialog button[data-value=save]").click()
    assert page.locator("#map.has-tiles").count() == 0


def test_page_geodesy_matches_the_server_s(page: Page) -> None:
    """The page's ENU <-> lat/lon (for the map), against pymap3d, up to 4 km from home."""
    home = PAPER.home
    points = [
        (e, n, u)
        for e in (-3000.0, -500.0, 0.0, 120.0, 2000.0)
        for n in (-2500.0, 0.0, 900.0)
        for u in (0.0, 80.0)
    ]
    exact = [geodetic_from_enu(home, e, n, u)[:2] for e, n, u in points]
    home_js = {
        "latitude_deg": home.latitude_deg,
        "longitude_deg": home.longitude_deg,
        "altitude_amsl_m": home.altitude_amsl_m,
    }
    ours = page.evaluate(
        """async ([home, points]) => {
            const geo = await import("/js/geo.js");
            const plane = geo.tangentPlane(home);
            return points.map(([e, n, u]) => [...plane.toLatLng(e, n, u), ...plane.toEnu(
                ...plane.toLatLng(e, n))]);
        }""",
        [home_js, points],
    )
    for (e, n, u), (lat, lon, e_back, n_back), (lat_x, lon_x) in zip(
        points, ours, exact, strict=True
    ):
        # Both positions seen from home, on the ground: the horizontal error in metres.
        e1, n1, _ = enu_from_geodetic(home, lat, lon, home.altitude_amsl_m)
        e2, n2, _ = enu_from_geodetic(home, float(lat_x), float(lon_x), home.altitude_amsl_m)
        assert float(np.hypot(e1 - e2, n1 - n2)) < 1e-3, (e, n, u)
        assert abs(e_back - e) < 1e-3 and abs(n_back - n) < 1e-3, "there and back"


def test_page_path_classification_catches_a_cusp_between_samples(page: Page) -> None:
    """A heading change of 120 degrees within one 3.5 m sample step shows as over the limit."""
    result = page.evaluate(
        """async () => {
            const { classifyPath } = await import("/js/preview.js");
            const p = [], v = [], kappa = [], leg = [], kind = [];
            for (let i = 0; i < 20; i += 1) {  // east, then (after sample 9) north-west
                const turn = i >= 10;
                p.push(turn ? [31.5 - 1.75 * (i - 9), 3.0 * (i - 9), 50] : [3.5 * i, 0, 50]);
                v.push(turn ? [-7, 12.1, 0] : [14, 0, 0]);
                kappa.push(0.001);  // the samples themselves miss the cusp
                leg.push(0);  // the first leg: violations name legs by the report's index
                kind.push("bernstein");
            }
            const settings = {cruise_airspeed_m_s: 14, bank_limit_deg: 35, kappa_max: 0.02};
            const flagged = classifyPath({p, v, kappa, leg, kind}, [{leg: 0, kind: "kappa"}],
                                         settings);
            const calm = classifyPath({p, v, kappa, leg, kind}, [], settings);
            return {flagged: flagged.map(x => x.cls), calm: calm.map(x => x.cls)};
        }"""
    )
    assert result["flagged"][9] == "over"
    assert result["flagged"][0] == "ok" and result["flagged"][15] == "ok"
    assert result["calm"][9] == "near", "past the limit but not reported: near, not over"
