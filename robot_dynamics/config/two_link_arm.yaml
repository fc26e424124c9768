# The lecture's planar two-link arm (Robot Dynamics, lecture 29; docs/model.md#two-link-arm).
# Standard DH with each frame at the distal end of its link; uniform solid cylinders along the links' x axes,
# centre of mass at −L/2 in the link's frame; gravity along −Y of the base frame.
name: two_link_arm
convention: standard
parameters:
  L1: 0.5     # m
  L2: 0.4     # m
  m1: 3.0     # kg
  m2: 2.0     # kg
  r: 0.03     # m, radius of both cylinders
  g: 9.81     # m/s²
gravity: [0, -g, 0]
joints:
  - name: joint1
    type: revolute
    a: L1
    alpha: 0
    d: 0
    theta: 0
    link:
      name: link1
      mass: m1
      com: [-L1/2, 0, 0]
      cylinder: {length: L1, radius: r, axis: x}
  - name: joint2
    type: revolute
    a: L2
    alpha: 0
    d: 0
    theta: 0
    link:
      name: link2
      mass: m2
      com: [-L2/2, 0, 0]
      cylinder: {length: L2, radius: r, axis: x}
