"""One assistant for every driver (``make reproduce-population``): a driver population, held-out drivers,
changes of driver, and the calibrations chosen on training drivers."""
