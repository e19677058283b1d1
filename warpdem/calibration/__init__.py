"""Close the loop with measured data: residual → the effect the model lacks → add it → error before and after.

- :mod:`~warpdem.calibration.measured`: the measured-data CSV (conditions, quantities, units).
- :mod:`~warpdem.calibration.effects`: the candidate effects (parts of the contact law) and their ranges.
- :mod:`~warpdem.calibration.runs`: the cached DEM runs (the sweep machinery underneath).
- :mod:`~warpdem.calibration.loop`: the procedure itself (:func:`calibrate`).
- :mod:`~warpdem.calibration.stats`, :mod:`~warpdem.calibration.report`: statistics and the report.
"""

from .effects import Effect, library
from .loop import Calibration, CalibrationError, calibrate
from .measured import MeasuredData, MeasuredDataError, measured_from_rows, read_measured

__all__ = ["calibrate", "Calibration", "CalibrationError", "Effect", "library", "MeasuredData",
           "MeasuredDataError", "measured_from_rows", "read_measured"]
