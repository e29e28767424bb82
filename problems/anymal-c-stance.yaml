# ANYbotics ANYmal C's left-front leg landing with the other three feet on the ground.
description: >-
  ANYmal C (example-robot-data, anymal_c_simple_description) at its neutral configuration (every
  joint at 0), free-flying base; the foot LF_FOOT strikes the ground while RF_FOOT, LH_FOOT and
  RH_FOOT are in contact. Q is the base origin; sigma_max is the full 3x3 one.
leg:
  urdf: anymal_c_simple_description/urdf/anymal.urdf
  base: base
  foot: LF_FOOT
  stance: [RF_FOOT, LH_FOOT, RH_FOOT]
