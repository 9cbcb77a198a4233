"""Current loop (MCC card PI, SCR amplifier, armature circuit) and velocity loop (counter-torque card lead/lag); the drive node."""
