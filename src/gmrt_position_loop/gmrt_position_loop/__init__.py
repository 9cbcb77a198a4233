"""Servo-computer position loop (G2, bilinear at T = 0.1 s, DAC, encoder) and the command source (step, ramp, sidereal track, test signals)."""
