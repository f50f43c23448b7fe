"""The page's vehicle list, new-mission settings and g come from the server.

In real headless Chromium against `gcs serve`: the vehicle list is the registry's kinds
with their labels and a new mission starts with :class:`gcs.mission.MissionSettings`'s
values; then, with the server's answers altered on their way to the page (another
kind, other defaults, another g), the page shows the altered ones, so it keeps no copy
of its own.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import Page, Route

from gcs.mission import MissionSettings
from gcs.vehicle.registry import KINDS
from tests.support.browser import HostGuard, PageErrors, Server, gcs_serve, guarded_browser

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]

FORM_FIELDS = ("cruise_airspeed_m_s", "bank_limit_deg", "kappa_max", "replan_rate_hz", "degree")


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with gcs_serve("--vehicle", "pointmass", "--no-3d") as s:
        yield s


@pytest.fixture(scope="module")
def context(server: Server) -> Iterator[tuple[Any, HostGuard]]:
    with guarded_browser(server) as ctx:
        yield ctx


def _open(
    context: tuple[Any, HostGuard], server: Server, setup: Any = None
) -> tuple[Page, PageErrors]:
    ctx, guard = context
    page = ctx.new_page()
    guard.watch(page)
    errors = PageErrors(page)
    if setup is not None:
        setup(page)
    page.goto(server.url + "/#plan")
    page.wait_for_selector("body.ready")
    return page, errors


def _vehicle_options(page: Page) -> list[list[str]]:
    page.wait_for_function("() => document.querySelectorAll('#backend-select option').length > 0")
    return page.evaluate(
        "() => [...document.querySelectorAll('#backend-select option')]"
        ".map((o) => [o.value, o.textContent])"
    )


def _new_mission_form(page: Page) -> dict[str, float]:
    """Start a new mission from the page; the settings its form shows."""
    page.locator("#btn-new").click()
    page.wait_for_function("() => gcs.draft.id === null")
    return page.evaluate(
        """(names) => Object.fromEntries(names.map((n) =>
            [n, Number(document.querySelector(`#settings-form [name=${n}]`).value)]))""",
        list(FORM_FIELDS),
    )


def test_the_page_shows_the_servers_kinds_and_defaults(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    page, errors = _open(context, server)
    assert _vehicle_options(page) == [[k.name, k.label] for k in KINDS]
    defaults = dataclasses.asdict(MissionSettings())
    # A new mission names no airframe (the server does not serve a setting that is None),
    # and is planned for still air (not served either).
    assert defaults.pop("airframe") is None
    assert defaults.pop("plan_wind_m_s") == 0.0
    form = _new_mission_form(page)
    assert form == {name: defaults[name] for name in FORM_FIELDS}
    assert page.evaluate("() => gcs.draft.mission.settings") == defaults
    errors.assert_clean()
    page.close()


def test_what_the_server_says_is_what_the_page_shows(
    context: tuple[Any, HostGuard], server: Server
) -> None:
    altered = {
        "cruise_airspeed_m_s": 17.5,
        "bank_limit_deg": 40.0,
        "kappa_max": 0.015,
        "degree": 7,
        "replan_rate_hz": 5.0,
        "loop_to": None,
        "loop_repeat": 3,
    }
    g_m_s2 = 9.0
    extra = {
        "id": "glider",
        "label": "Test glider over TCP",
        "simulated": False,
        "description": "a kind the page has never heard of",
        "needs_connection": True,
        "example": "tcp:127.0.0.1:5760",
    }

    def server_info(route: Route) -> None:
        body = route.fetch().json()
        body.update(settings_defaults=altered, gravity_m_s2=g_m_s2)
        route.fulfill(status=200, content_type="application/json", body=json.dumps(body))

    def backends(route: Route) -> None:
        body = route.fetch().json()
        route.fulfill(status=200, content_type="application/json", body=json.dumps([*body, extra]))

    def setup(page: Page) -> None:
        page.route("**/api/server", server_info)
        page.route("**/api/vehicle/backends", backends)

    page, errors = _open(context, server, setup)
    # Another kind appears under its label, and asks for its connection as the server says.
    options = _vehicle_options(page)
    assert options == [*[[k.name, k.label] for k in KINDS], [extra["id"], extra["label"]]]
    page.locator("a[data-tab=fly]").click()
    page.wait_for_function("() => document.body.dataset.view === 'fly'")
    page.locator("#backend-select").select_option("glider")
    assert page.locator("#connection-field").is_visible()
    assert page.locator("#connection-input").get_attribute("placeholder") == extra["example"]
    page.locator("#backend-select").select_option(KINDS[0].name)
    assert page.locator("#connection-field").is_hidden()

    # A new mission starts with the served defaults; the bank limit's curvature uses the
    # served g: g tan(phi) / V^2.
    page.locator("a[data-tab=plan]").click()
    page.wait_for_function("() => document.body.dataset.view === 'plan'")
    form = _new_mission_form(page)
    assert form == {name: altered[name] for name in FORM_FIELDS}
    assert page.evaluate("() => gcs.draft.mission.settings") == altered
    kappa = g_m_s2 * math.tan(math.radians(40.0)) / 17.5**2
    assert f"κ ≤ {kappa:.4f} 1/m" in page.locator("#bank-derived").inner_text()
    assert page.evaluate("async () => (await import('/js/geo.js')).GRAVITY_M_S2") == g_m_s2
    errors.assert_clean()
    page.close()
