# The most common bench set-up: one leg whose torso slides on a vertical rail (test rig).
description: >-
  A planar two-link leg on a test rig: the torso (12 kg) slides on a vertical rail and cannot turn,
  the foot lands with the knee at 70-110 degrees. Choose how the shank's and the thigh's masses are
  distributed (centre of mass and radius of gyration of each) for the least worst-case shock at the
  hip; the rail takes every torque, so only the torso's vertical motion is left to the shock.
leg:
  template: two-link
  rig: {rail: [0, 1, 0]}
parameters:
  a1: {min: 0.06, max: 0.16, init: 0.12}
  b1: "0.2 - a1"
  r1: {min: 0.03, max: 0.09, init: 0.06}
  a2: {min: 0.05, max: 0.15, init: 0.1}
  b2: "0.2 - a2"
  r2: {min: 0.03, max: 0.09, init: 0.06}
scenarios:
  knee_angle: [70, 90, 110]
