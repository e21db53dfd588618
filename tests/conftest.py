"""Shared fixtures: the Bebop 2 airframe file and the plant parameters built from it."""
import pytest

from flightstack import schema
from sitl.vehicle import build_plant_params


@pytest.fixture(scope="session")
def airframe():
    """The validated ``params/airframes/bebop2.yaml`` (plain nested dicts, numpy arrays)."""
    return schema.load(schema.resolve("bebop2", "airframes"), schema.AIRFRAME_SCHEMA)


@pytest.fixture
def plant_process(tmp_path):
    """The SITL plant process (``flight_nofault``: 512 Hz ticks, in hover, its initial command the
    trim) behind its MAVLink port on 127.0.0.1, constructed but not running."""
    from sitl.plant_process import PlantProcess
    p = PlantProcess("flight_nofault", None, ("127.0.0.1", 0), tmp_path / "plant")
    yield p
    p.tlog.close()
    p.link.close()


@pytest.fixture
def vehicle(tmp_path):
    """The ground-station vehicle in process (``tests/inprocess.py``, ``flight_gcs``): on the
    ground, disarmed, POSITION."""
    from inprocess import InProcessVehicle
    v = InProcessVehicle(tmp_path / "stack")
    yield v
    v.close()


@pytest.fixture(scope="session")
def plant(airframe):
    """:class:`sitl.vehicle.PlantParams` of the Bebop 2."""
    return build_plant_params(airframe)


def pytest_addoption(parser):
    parser.addoption("--poll-speed", type=float, default=1.0, metavar="F",
                     help="call the launcher's while_flying F times as often as usual (0.3: polls 3.3x further "
                          "apart; 3: 3x closer), to show that no test depends on the poll")


def pytest_configure(config):
    import sitl.launcher
    speed = config.getoption("--poll-speed")
    if not speed > 0:
        raise pytest.UsageError(f"--poll-speed: expected a number > 0, got {speed}")
    sitl.launcher.POLL_S = sitl.launcher.POLL_S / speed
