"""Graph runner (gmrt up), a ros2 run/param shim, bag recording and replay."""
