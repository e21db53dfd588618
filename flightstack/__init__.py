"""The flight stack: INDI-SMC/SMDO (and NDI-SMC/SMDO, plain INDI) for a quadrotor, a fixed-rate
loop that speaks MAVLink to a plant and to ground stations. Importing it points numba's kernel
cache at a folder keyed by the sources (``flightstack.jit.use_source_keyed_cache``)."""
from flightstack.jit import use_source_keyed_cache

use_source_keyed_cache()
