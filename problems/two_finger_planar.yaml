# The planar two-finger hand of the thesis' Section 5.3.3 (Fig. 5.4): unit links of
# 1 kg (slender rods, I_zz = m / 12 about the centre of mass), a 1 kg block 2 m wide,
# point contacts with friction mu = 0.8, gravity along -y.  The block tracks the
# section's circle (x = 0.1 sin t, y = c2 + 0.1 cos t, alpha = 0.1 sin t) from 5 cm off
# it under Theorem 5.1's coordinated control, gains e'' + 8 e' + 16 e = 0.
#
# Four runs: the thesis' analytic allocation x = G^+ w + x_o^d (eq. 5.19) without
# internal force (the contacts slip: Fig. 5.6) and with a 10 N squeeze (Fig. 5.7),
# and the per-tick SOCP allocation inside the friction cones (margin 0.5 N), with and
# without the squeeze.
#   gforce run problems/two_finger_planar.yaml
name: two_finger_planar
description: >
  Section 5.3.3: coordinated control of a block by two planar fingers along the thesis'
  circle, with and without internal force, analytic and SOCP contact-force allocation.
hand:
  fingers:
    - name: right                 # the thesis' finger 1 (theta_11, theta_12)
      base: {position: [1.0, 0.0]}
      planar: {lengths: [1.0, 1.0], masses: [1.0, 1.0]}
    - name: left                  # finger 2: its second joint turns about -z
      base: {position: [-1.0, 0.0]}
      planar: {lengths: [1.0, 1.0], axes: [1, -1], masses: [1.0, 1.0]}
object:
  mass: 1.0
  planar: true
  shape: {type: box, size: [2.0, 2.0]}
  pose: {position: [0.0, 1.4142135623730951]}      # theta_11 = pi / 4
contacts:
  - {model: point, mu: 0.8, point: [1.0, 0.0], normal: [1.0, 0.0]}
  - {model: point, mu: 0.8, point: [-1.0, 0.0], normal: [-1.0, 0.0]}
configuration:
  q: [0.8, 1.5, 2.3, 1.5]         # the initial guess: elbows outward
  ik: true
trajectories:
  circle: {type: circle, c1: 0.1, c2: 1.3142135623730951, c3: 0.1, omega: 1.0}
controllers:
  coordinated:
    law: thm5.1
    gains: {omega: 4.0, zeta: 1.0}
    allocation: analytic
    squeeze: 0.0
simulation:
  t_final: 1.0
  dt: 0.002
  gravity: [0.0, -9.81, 0.0]
  start_offset: [0.05, 0.0]       # start 5 cm off the circle
  frames: 15
analyses:
  - type: force_closure
  - {type: simulate, name: track, trajectory: circle, controller: coordinated}
sweep:
  cases:                          # allocation and its options go together
    - {controllers.coordinated.allocation: analytic}
    - {controllers.coordinated.allocation: socp, controllers.coordinated.margin: 0.5}
  parameters:
    - {path: controllers.coordinated.squeeze, values: [0.0, 10.0]}
