"""firmware_sim: the vehicle's computers - bus, clock, supervisor, tasks and algorithms.

Never imports plant/: the firmware knows the world only through measurements.
"""
