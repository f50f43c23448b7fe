"""The Campaigns view in real headless Chromium against `gcs serve`: start a campaign of a
stored mission, watch it finish, see its plots and worst flights, open one in History."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support.browser import HostGuard, PageErrors, Server, gcs_serve, guarded_browser

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(1200)]
CAMPAIGN_DEADLINE_MS = 900_000

WEB_JS = Path(__file__).resolve().parents[1] / "web" / "js"


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve("--vehicle", "pointmass", "--no-3d") as s:
        yield s


@pytest.fixture(scope="module")
def context(server: Server) -> Iterator[tuple[Any, HostGuard]]:
    with guarded_browser(server) as ctx:
        yield ctx


def test_every_campaign_field_the_view_reads_is_in_the_openapi_document(server: Server) -> None:
    source = (WEB_JS / "campaigns.js").read_text()
    body = re.search(r"CAMPAIGN_READS = \[(.*?)\];", source, re.S)
    assert body
    fields = re.findall(r'"([^"]+)"', body.group(1))
    schema = server.get("/openapi.json")["components"]["schemas"]["CampaignOut"]["properties"]
    assert fields and not set(fields) - set(schema), sorted(set(fields) - set(schema))
    # What renderDetail and renderList read off a campaign is listed.
    read = set(re.findall(r"(?<![\w.])c\.([a-z_]+)", source))
    assert read and not read - set(fields), sorted(read - set(fields))


def _start_from_the_page(page: Any, server: Server, values: dict[str, str]) -> None:
    """Open the Campaigns view, fill its form for the paper mission, start, wait to the end."""
    page.goto(server.url + "/#campaigns")
    page.wait_for_selector("body.ready")
    page.wait_for_function(
        "() => document.querySelectorAll('#campaigns-view select option').length > 0"
    )
    paper = page.evaluate(
        "() => [...document.querySelectorAll('#campaigns-view select[name=mission_id] option')]"
        ".find((o) => o.textContent === 'paper_mission').value"
    )
    page.evaluate(
        """([paper, values]) => {
            const f = gcs.campaigns.form;
            f.mission.value = paper;
            f.froms.value = "0";
            f.turbulence.value = "none";
            f.seeds.value = "1";
            f.vehicle.value = "pointmass";
            for (const [name, value] of Object.entries(values)) f[name].value = value;
        }""",
        [paper, values],
    )
    campaigns = len(server.get("/api/campaigns"))
    page.locator("#btn-campaign-start").click()
    page.wait_for_function(
        "(n) => (document.querySelector('#campaign-detail h2')?.textContent ?? '')"
        ".startsWith(`Campaign ${n}:`)",
        arg=campaigns + 1,
    )
    # Laps of the paper mission at nice +10 and below: on a loaded machine minutes (a
    # deadline to catch a hang, not a speed).
    page.wait_for_selector("#campaign-detail .state-done", timeout=CAMPAIGN_DEADLINE_MS)


@pytest.fixture
def watched(context: tuple[Any, HostGuard]) -> Iterator[tuple[Any, PageErrors]]:
    """A new page, with its errors and its requests to other hosts checked at the end."""
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    errors = PageErrors(page)
    yield page, errors
    errors.assert_clean()
    guard.assert_clean()
    page.close()


def test_a_campaign_from_the_page_to_a_flight_in_history(
    watched: tuple[Any, PageErrors], server: Server
) -> None:
    page, _ = watched
    _start_from_the_page(page, server, {"speeds": "2,5"})
    assert "2 / 2 flights" in page.locator("#campaign-detail").inner_text()
    page.wait_for_function(
        "() => [...document.querySelectorAll('#campaign-detail .plots img')]"
        ".filter((i) => i.complete && i.naturalWidth > 0).length === 3"
    )
    rows = page.locator("#campaign-worst tbody tr")
    assert rows.count() == 2
    rows.first.get_by_role("button", name="Open in History").click()
    page.wait_for_function("() => document.body.dataset.view === 'history'")
    page.wait_for_function(
        "() => [...document.querySelectorAll('#flights-table tbody tr')]"
        ".some((r) => r.textContent.includes('(campaign'))"
    )


def test_a_refused_combination_is_listed_apart_with_its_reason(
    watched: tuple[Any, PageErrors], server: Server
) -> None:
    page, _ = watched
    # The aerosonde's envelope starts above the paper mission's 14 m/s cruise; two fields.
    values = {"speeds": "0", "aircraft": "bixler3,aerosonde", "fieldAlts": "0,1500"}
    _start_from_the_page(page, server, values)
    offered = page.eval_on_selector_all("#campaign-airframes option", "os => os.map(o => o.value)")
    assert {"bixler3", "aerosonde"} <= set(offered), offered
    detail = page.locator("#campaign-detail")
    assert "2 refused" in page.locator("#campaign-detail .campaign-counts").inner_text()
    assert page.locator("#campaign-detail .campaign-counts .state-refused").count() == 1
    refused = page.locator("#campaign-refused").inner_text()
    assert "2 ×" in refused and "outside the aerosonde's" in refused, refused
    assert "--aircraft aerosonde" in refused
    # The worst flights are of flights that flew, each with its aircraft and field.
    worst = detail.locator("#campaign-worst tbody tr")
    assert worst.count() == 2
    text = detail.locator("#campaign-worst").inner_text()
    assert "aerosonde" not in text and "bixler3" in text
    assert "0 m" in text and "1500 m" in text, text
