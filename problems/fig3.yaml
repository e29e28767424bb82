# Fig. 3 of Singh & Featherstone (2020): the ideal three-link leg, no motors.
description: >-
  The paper's ideal planar three-link leg (a_i b_i = r_i^2) in isolation, the upper leg a free 0.4 m,
  5 kg rod; ankle at 90 degrees. Sweep ankle_angle and r2 to redraw Fig. 3.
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
  ankle_angle: 90      # degrees, interior angle at the ankle
