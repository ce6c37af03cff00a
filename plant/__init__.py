"""plant: the world - vehicle dynamics, seaway, current and propulsion.

Pure functions of (state, input, dt); the plant process wraps them. Nothing here
imports firmware_sim, drivers or hil.
"""
