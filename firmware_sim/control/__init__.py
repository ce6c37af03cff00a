"""Firmware control algorithms of the DCC and its chapter-V baselines.

smc (Case III / DCC surge law), lqr (Cases I and II), ekf (asynchronous EKF of chapter VI),
ar (autoregressive disturbance models), voltage_map (commanded speed -> motor voltage),
linear_dcc (the DCC loop linearised about holding station: ADV -> propeller response).
All are designed on firmware_sim.model, never on plant/.
"""
