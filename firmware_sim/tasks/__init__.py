"""The Phoenix's real tasks on the executive framework (wired in :mod:`firmware_sim.phoenix`):
sensor acquisition (:mod:`.sensors`, over :mod:`.serial_sensor`), navigation
(:mod:`.navigation`), the DCC (:mod:`.dcc`) and the motor output (:mod:`.motor`)."""
