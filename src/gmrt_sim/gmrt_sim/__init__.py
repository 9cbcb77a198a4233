"""Runners: the fast batch simulator of the full nonlinear hybrid axis, its reference integration, and the in-process graph runner."""
