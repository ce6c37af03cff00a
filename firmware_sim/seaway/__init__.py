"""firmware_sim.seaway: the vehicle as a mobile wave and current sensor (dissertation ch. VII).

Everything here works on MEASUREMENTS only (never imports plant/): water velocities from the
ADV/DVL rotated to North-East-Down, or a buoy's displacements. It is deliberately written
apart from the plant's wave synthesis (plant/seaway), which the tests check it against.

Conventions at every public surface:

* frequencies in Hz unless named ``omega`` [rad/s]; spectra one-sided [unit^2/Hz];
* horizontal frames: inputs are (north, east) or NED; internally the directional moments
  a1, b1, a2, b2 are taken on cartesian axes x = east, y = north, angles anticlockwise from
  east, direction of PROPAGATION ("toward") - the oceanographic textbook form;
* every direction that leaves a public function is nautical "from", degrees true
  (clockwise from true north, where the waves come from), named ``*_from_deg``; the
  conversion is from = (270 - theta_toward_cartesian) mod 360.

Modules: :mod:`waves` (dispersion, depth transfer), :mod:`spectra` (Welch auto/cross
spectra, degrees of freedom), :mod:`directional` (moments, cos-2s fit, MEM, Doppler,
the whole estimate), :mod:`mission` (heading command), :mod:`current` (set and drift).
"""
