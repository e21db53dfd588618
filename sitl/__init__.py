"""The plant: a Bebop 2 with the identified aerodynamic model, its sensors, and the runners that fly
the flight stack against it (in process, as two MAVLink processes, studies)."""
import flightstack  # noqa: F401  (numba's kernel cache, keyed by the sources: flightstack.jit)
