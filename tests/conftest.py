"""Shared fixtures: the Bebop 2 airframe file and the plant parameters built from it."""
import pytest

from flightstack import params
from sitl.vehicle import build_plant_params


@pytest.fixture(scope="session")
def airframe():
    """The validated ``params/airframes/bebop2.yaml`` (plain nested dicts, numpy arrays)."""
    return params.load(params.resolve("bebop2", "airframes"), params.AIRFRAME_SCHEMA)


@pytest.fixture(scope="session")
def plant(airframe):
    """:class:`sitl.vehicle.PlantParams` of the Bebop 2."""
    return build_plant_params(airframe)
