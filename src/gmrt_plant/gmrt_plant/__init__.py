"""Plant of one GMRT antenna axis: four-inertia mechanics, brushed DC motor, friction, backlash, hardware limits, wind-gust torque; plant and wind nodes."""
