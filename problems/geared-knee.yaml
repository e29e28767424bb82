# A gear ratio as a design variable (appendix, case 2).
description: >-
  The Fig. 5 leg with a knee motor (rotor 1e-4 kg m^2, housed in the upper leg) landing with the
  ankle opened to 100-110 degrees, where a geared knee motor can lower the shock. Choose the knee
  gear ratio (either sign) and the lower leg's radius of gyration for the least worst-case shock.
leg:
  template: three-link
parameters:
  knee_rotor_inertia: 1.0e-4
  knee_gear: {min: -30, max: 30, init: 10}
  r2: {min: 0.14, max: 0.20, init: 0.16}
scenarios:
  ankle_angle: [100, 105, 110]
