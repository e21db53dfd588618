"""Post-flight analysis: the flight data model, metrics, figures, and the fsa command."""
import flightstack  # noqa: F401  (numba's kernel cache, keyed by the sources: flightstack.jit)
