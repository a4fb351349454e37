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
    StageForcing,
    World,
    clear_wind_tables,
    interval_stage_times,
    perturbed_plant,
    perturbed_world,
    stage_times,
)
from quadmpc.world.forces import (
    ConstantDisturbance,
    DisturbanceSum,
    Wind,
    vector3,
)

__all__ = [
    "TABLE_CACHE_SIZE",
    "ConstantDisturbance",
    "DisturbanceSum",
    "Measurement",
    "ModelMismatch",
    "Perturbation",
    "SensorNoise",
    "StageForcing",
    "WeakMotor",
    "Wind",
    "World",
    "clear_wind_tables",
    "interval_stage_times",
    "perturbed_plant",
    "perturbed_world",
    "stage_times",
    "vector3",
]
