"""What the flight stack would see in flight: IMU, OptiTrack over Wi-Fi, ESC telemetry; every model
behind one interface (``base.SensorModel``: stepped per tick with the ``base.TrueState``), the
models of a flight with their seeded streams in ``suite.Sensors``."""
