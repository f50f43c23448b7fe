"""The registry of vehicle kinds: the specs it accepts, the vehicles it builds, the reasons
it gives, and the command line that reads it."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.cli import main
from gcs.core.wind import Wind
from gcs.mission import Home
from gcs.vehicle.registry import (
    BY_NAME,
    DEFAULT_SPEC,
    KINDS,
    kind_of,
    make_vehicle,
    parse_spec,
    spec_forms,
    split_spec,
)

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
HOME = Home(47.397742, 8.545594, 488.0)

# Every accepted form and what it names: (spec, kind, connection).
ACCEPTED = [
    ("jsbsim", "jsbsim", None),
    ("pointmass", "pointmass", None),
    ("mavlink:udpin:0.0.0.0:14540", "mavlink", "udpin:0.0.0.0:14540"),
    ("mavlink:udpout:127.0.0.1:14560", "mavlink", "udpout:127.0.0.1:14560"),
    ("mavlink:tcp:127.0.0.1:5760", "mavlink", "tcp:127.0.0.1:5760"),
]

# Every refused form and a piece of its one-line reason.
REFUSED = [
    ("submarine", "expected jsbsim, pointmass or mavlink:CONNECTION"),
    ("", "expected jsbsim, pointmass or mavlink:CONNECTION"),
    ("mavlink", "needs a connection string, e.g. udpin:0.0.0.0:14540"),
    ("mavlink:", "needs a connection string"),
    ("mavlink:nonsense", "mavlink:nonsense"),
    ("mavlink:udpin:1.2.3", "udpin"),
    ("jsbsim:udpin:0.0.0.0:14540", "takes no connection string"),
    ("pointmass:x", "takes no connection string"),
]


def test_names_are_unique_and_the_default_is_a_kind() -> None:
    names = [k.name for k in KINDS]
    assert len(set(names)) == len(names) == len(BY_NAME)
    assert list(BY_NAME) == names
    assert kind_of(DEFAULT_SPEC).simulated
    # A kind that needs a connection shows an example of one, and it is accepted.
    for kind in KINDS:
        if kind.needs_connection:
            assert (
                kind.example
                and parse_spec(kind.name, kind.example) == f"{kind.name}:{kind.example}"
            )


@pytest.mark.parametrize(("spec", "name", "connection"), ACCEPTED)
def test_accepted_specs(spec: str, name: str, connection: str | None) -> None:
    kind, conn = split_spec(spec)
    assert (kind.name, conn) == (name, connection)
    assert parse_spec(name, connection) == spec  # the server's form gives the same spec


@pytest.mark.parametrize(("spec", "reason"), REFUSED)
def test_refused_specs_say_why_in_one_line(spec: str, reason: str) -> None:
    with pytest.raises(ValueError) as err:
        split_spec(spec)
    text = str(err.value)
    assert reason in text and "\n" not in text
    with pytest.raises(ValueError):
        make_vehicle(spec, HOME)


def test_the_servers_form_names_the_backends() -> None:
    with pytest.raises(ValueError, match="unknown backend 'submarine': jsbsim, pointmass or"):
        parse_spec("submarine", None)
    with pytest.raises(ValueError, match="takes no connection"):
        parse_spec("pointmass", "udpin:0.0.0.0:14540")


def test_simulators_are_built_by_name_with_their_options() -> None:
    pointmass = make_vehicle("pointmass", HOME, Wind(3.0, 90.0))
    assert pointmass.info.name == "pointmass" and pointmass.info.simulated
    with pytest.raises(ValueError, match="no turbulence model"):
        make_vehicle("pointmass", HOME, turbulence="light")
    with pytest.raises(ValueError, match="turbulence 'gale'"):
        make_vehicle("pointmass", HOME, turbulence="gale")
    with pytest.raises(ValueError, match="needs a home"):
        make_vehicle("jsbsim", None)


def test_a_mavlink_spec_builds_a_vehicle_that_is_not_yet_connected() -> None:
    from gcs.vehicle.px4 import MavlinkVehicle

    vehicle = make_vehicle("mavlink:udpin:127.0.0.1:0", None)
    try:
        assert isinstance(vehicle, MavlinkVehicle)
        assert vehicle.connection == "udpin:127.0.0.1:0"
        assert not kind_of("mavlink:udpin:127.0.0.1:0").simulated
    finally:
        vehicle.close()


def test_the_command_line_offers_the_registrys_kinds(capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("fly", "serve"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        help_text = " ".join(capsys.readouterr().out.split())
        assert spec_forms() in help_text, command
    with pytest.raises(SystemExit):
        main(["sitl", "--help"])
    sitl_help = capsys.readouterr().out
    simulated = ",".join(k.name for k in KINDS if k.simulated)
    assert f"--vehicle {{{simulated}}}" in sitl_help


def test_gcs_fly_refuses_an_unknown_vehicle_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["fly", str(EXAMPLES / "simple.waypoints"), "--vehicle", "submarine"]) == 2
    err = capsys.readouterr().err.strip()
    assert "vehicle 'submarine': expected " + spec_forms() in err and "\n" not in err


def test_gcs_sitl_refuses_a_kind_that_is_not_simulated(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["sitl", "--vehicle", "mavlink"]) == 2
    assert "invalid choice: 'mavlink'" in capsys.readouterr().err
