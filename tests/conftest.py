"""Fixtures shared by every test module; the helpers themselves live in ``tests.support``."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from gcs.mission import Mission
from tests.support.missions import HOME as HOME
from tests.support.missions import enu_mission as enu_mission


@pytest.fixture
def make_mission() -> Callable[..., Mission]:
    return enu_mission
