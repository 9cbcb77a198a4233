"""Optimal controllers for the eq 3.16 design model: LQR, LQ tracker, Kalman estimator, LQG, LQ tracking with integral action; the LQG node."""
