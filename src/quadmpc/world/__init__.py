"""The world around the vehicle: external forces (wind, gusts, constant disturbances), model
mismatch, faults and what the sensors report."""

from quadmpc.world.disturbances import (
    ModelMismatch,
    Perturbation,
    SensorNoise,
    WeakMotor,
)
from quadmpc.world.environment import (
    TABLE_CACHE_SIZE,
    Measurement,
    World,
    clear_wind_tables,
    perturbed_plant,
    perturbed_world,
)
from quadmpc.world.forces import (
    ConstantDisturbance,
    DisturbanceSum,
    Wind,
)

__all__ = [
    "TABLE_CACHE_SIZE",
    "ConstantDisturbance",
    "DisturbanceSum",
    "Measurement",
    "ModelMismatch",
    "Perturbation",
    "SensorNoise",
    "WeakMotor",
    "Wind",
    "World",
    "clear_wind_tables",
    "perturbed_plant",
    "perturbed_world",
]
