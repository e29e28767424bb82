# Fig. 5 (top) of Singh & Featherstone (2020): the Fig. 3 leg with a geared ankle motor.
description: >-
  The Fig. 3 leg (r2 = 0.2 m) with an ankle motor: rotor inertia 1e-4 kg m^2 behind a perfect
  10:1 gear, housed in the lower leg (appendix, case 2). Override ankle_gear, or set the knee
  motor's knee_rotor_inertia and knee_gear, to redraw the rest of Fig. 5.
leg:
  template: three-link
parameters:
  a1: 0.20
  b1: 0.05
  m1: 2.0
  r1: 0.10
  a2: 0.25
  b2: 0.16
  m2: 4.0
  r2: 0.20
  ankle_angle: 90
  ankle_rotor_inertia: 1.0e-4
  ankle_gear: 10
