"""What the flight stack would see in flight: IMU, OptiTrack over Wi-Fi, ESC telemetry."""
