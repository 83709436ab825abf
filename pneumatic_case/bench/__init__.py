"""The bench: the realistic plant, friction, servovalves, sensors, scenarios, closed-loop simulation and the calibration a test bench does."""
