"""The sensor registry: one definition per sensor, which every part of navlab loops over.

``registry`` (which sensors exist, in order; :func:`registry.get`), ``base`` (what a definition
holds), ``context`` (the compiled boundary of a measurement model), ``files`` (their D.2 files),
``configs`` (the ini files assembled from the definitions), and one module per sensor: ``imu``,
``posm``, ``depthm``, ``dvl``, ``cmps``, ``zupt``.
"""

from navlab.sensors.files import present_sensors, read_sensor, sensor_file_names, write_sensor
from navlab.sensors.registry import (aiding_names, aiding_sensors, bias_model, bias_models, get,
                                     imu, measurements, pseudo_measurements, register, registered,
                                     sensor_names, unregister)

__all__ = ["present_sensors", "read_sensor", "sensor_file_names", "write_sensor", "aiding_names",
           "aiding_sensors", "bias_model", "bias_models", "get", "imu", "measurements",
           "pseudo_measurements", "register", "registered", "sensor_names", "unregister"]
