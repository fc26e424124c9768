# Unimation Puma 560 in standard DH, with the inertial parameters of Armstrong, Khatib & Burdick (1986) as compiled
# by P. Corke in the Robotics Toolbox model `mdl_puma560` (robotics-toolbox-matlab, models/mdl_puma560.m, "params of
# 8/95"; also roboticstoolbox-python models/DH/Puma560.py). Reference: P. Corke and B. Armstrong-Helouvry, "A search
# for consensus among model parameters reported for the PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608-1613.
#
# Geometry, masses, centres of mass (frame j, metres) and inertias about the centre of mass (frame-j axes, kg·m²,
# diagonal) are the toolbox's, with d1 = 0 as in the MATLAB model (the Python one adds a 0.672 m base height).
#
# Each joint's `drive` is the same model's motor and gearbox (roboticstoolbox-python 1.5.0, models/DH/Puma560.py,
# from the same paper): the rotor inertia Jm (kg·m²), the gear ratio G (negative for joints 1 and 3: the motor
# turns the other way), the viscous friction B (N·m·s/rad) and the Coulomb friction Tc (N·m) for motion in + and
# in −, all measured at the motor. The toolbox writes Tc as [Tc+, Tc−] with Tc− negative; here both are magnitudes.
# Reflected to the joint as the toolbox's rne does: G² Jm q̈ + G² B q̇ + |G| Tc(sign q̇) — the `drive` term, beside
# the rigid-body D(q) q̈ + h + C (the closed forms of `robot-dynamics derive` cover the rigid-body part only).
#
# Two of the published bodies are not physically valid (this project's model would load them with a warning):
#   - link 1: I = diag(0, 0.35, 0): the principal moments break the triangle inequality (0 + 0 < 0.35);
#   - link 3: I = diag(0.066, 0.086, 0.0125): 0.066 + 0.0125 < 0.086, the triangle inequality fails again.
# Both are repaired without changing a single torque: the changes lie in directions the dynamics cannot see.
#   - link 1 only ever turns about joint 1's axis (its frame's y axis) and its origin stays at the base origin, so
#     only its Iyy enters the dynamics: Ixx and Izz are set to Iyy/2 (a flat disc, the least that is valid). Its
#     mass stays the toolbox's 0 (Armstrong measured none; a mass at its origin would change no torque either).
#   - link 3's angular velocity is (q̇2 + q̇3) along its y axis plus q̇1 along a direction in its x-z plane, so adding
#     dI3 to both Ixx and Izz adds exactly dI3·q̇1²/2 to the kinetic energy, whatever the configuration; taking the
#     same dI3 off link 1's Iyy cancels it. dI3 = 0.00375 makes link 3 just valid (Ixx + Izz = Iyy).
# The test suite checks that this file gives the same D, h and C as the toolbox's published values (test_symbolic).
name: puma560
convention: standard
parameters:
  a2: 0.4318      # m
  a3: 0.0203      # m
  d3: 0.15005     # m
  d4: 0.4318      # m
  m1: 0           # kg, as in the toolbox: it enters no torque (see above)
  m2: 17.4        # kg
  m3: 4.8         # kg
  m4: 0.82        # kg
  m5: 0.34        # kg
  m6: 0.09        # kg
  dI3: 0.00375    # kg·m², moved from link 1's Iyy to link 3's Ixx and Izz (see above)
  g: 9.81         # m/s²
gravity: [0, 0, -g]
joints:
  - name: joint1
    type: revolute
    drive: {gear_ratio: -62.6111, rotor_inertia: 200e-6, viscous: 1.48e-3, coulomb: [0.395, 0.435]}
    a: 0
    alpha: pi/2
    d: 0
    link:
      name: link1
      mass: m1
      com: [0, 0, 0]
      inertia: ["(0.35 - dI3)/2", 0, 0, "0.35 - dI3", 0, "(0.35 - dI3)/2"]
  - name: joint2
    type: revolute
    drive: {gear_ratio: 107.815, rotor_inertia: 200e-6, viscous: 0.817e-3, coulomb: [0.126, 0.071]}
    a: a2
    alpha: 0
    d: 0
    link:
      name: link2
      mass: m2
      com: [-0.3638, 0.006, 0.2275]
      inertia: [0.13, 0, 0, 0.524, 0, 0.539]
  - name: joint3
    type: revolute
    drive: {gear_ratio: -53.7063, rotor_inertia: 200e-6, viscous: 1.38e-3, coulomb: [0.132, 0.105]}
    a: a3
    alpha: -pi/2
    d: d3
    link:
      name: link3
      mass: m3
      com: [-0.0203, -0.0141, 0.070]
      inertia: ["0.066 + dI3", 0, 0, 0.086, 0, "0.0125 + dI3"]
  - name: joint4
    type: revolute
    drive: {gear_ratio: 76.0364, rotor_inertia: 33e-6, viscous: 71.2e-6, coulomb: [11.2e-3, 16.9e-3]}
    a: 0
    alpha: pi/2
    d: d4
    link:
      name: link4
      mass: m4
      com: [0, 0.019, 0]
      inertia: [1.8e-3, 0, 0, 1.3e-3, 0, 1.8e-3]
  - name: joint5
    type: revolute
    drive: {gear_ratio: 71.923, rotor_inertia: 33e-6, viscous: 82.6e-6, coulomb: [9.26e-3, 14.5e-3]}
    a: 0
    alpha: -pi/2
    d: 0
    link:
      name: link5
      mass: m5
      com: [0, 0, 0]
      inertia: [0.3e-3, 0, 0, 0.4e-3, 0, 0.3e-3]
  - name: joint6
    type: revolute
    drive: {gear_ratio: 76.686, rotor_inertia: 33e-6, viscous: 36.7e-6, coulomb: [3.96e-3, 10.5e-3]}
    a: 0
    alpha: 0
    d: 0
    link:
      name: link6
      mass: m6
      com: [0, 0, 0.032]
      inertia: [0.15e-3, 0, 0, 0.15e-3, 0, 0.04e-3]
