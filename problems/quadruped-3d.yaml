# A 3-D leg: hip abduction out of the sagittal plane, landings at three abduction angles.
description: >-
  A quadruped leg in 3-D (HAA about x, HFE and KFE about the abducted y axis), torso 12 kg, all joints
  geared (rotors 5e-5 kg m^2, 9:1). Move the thigh's and the shank's mass along the links and choose
  their radii of gyration for the least worst-case full 3x3 shock at the torso's centre of mass, over
  landings at -15, 0 and +15 degrees of abduction, with the lower leg kept light near the foot.
leg:
  template: quadruped-3d
parameters:
  haa_rotor_inertia: 5.0e-5
  haa_gear: 9
  hfe_rotor_inertia: 5.0e-5
  hfe_gear: 9
  kfe_rotor_inertia: 5.0e-5
  kfe_gear: 9
  a_thigh: {min: 0.02, max: 0.20, init: 0.06}
  r_thigh: {min: 0.03, max: 0.10, init: 0.06}
  a_shank: {min: 0.02, max: 0.12, init: 0.07}
  r_shank: {min: 0.02, max: 0.08, init: 0.05}
derived:
  shank_moment: "m_shank * (a_shank**2 + r_shank**2)"
constraints:
  - "shank_moment <= 0.003"
scenarios:
  haa: [-15, 0, 15]
