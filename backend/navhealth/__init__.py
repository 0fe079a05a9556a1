"""NavHealth: condition monitoring of aircraft INS/GNSS navigation complexes.

The numerical core (``kinematics``, ``estimation``, ``diagnostics``, ``identification``,
``simulation``, ``flightlog``, ``sensor_model``) imports no web, database or queue code.
"""

__version__ = "0.1.0"
#: Version of the unified-cycle algorithm; bumped whenever results may change for equal input.
ALGORITHM_VERSION = "1"
