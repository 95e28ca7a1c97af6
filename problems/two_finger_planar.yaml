# The planar two-finger hand of the thesis' Section 5.3.3 (Fig. 5.4) holding a block
# under gravity: unit links of 1 kg (slender rods, I_zz = m / 12 about the centre of
# mass), a 1 kg block 2 m wide, point contacts with friction mu = 0.8.
#
# The sweep runs the grasp with and without an internal (squeezing) force.
#   gforce run problems/two_finger_planar.yaml
name: two_finger_planar
description: >
  Section 5.3.3: two 2-link fingers hold a block against gravity; force closure and
  per-tick force allocation of the holding wrench, without and with a 10 N squeeze.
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
  pose: {position: [0.0, 1.2], angle: 0.0}
contacts:
  - {model: point, mu: 0.8, point: [1.0, 0.0], normal: [1.0, 0.0]}
  - {model: point, mu: 0.8, point: [-1.0, 0.0], normal: [-1.0, 0.0]}
configuration:
  q: [0.8, 1.5, 2.3, 1.5]         # the initial guess: elbows outward
  ik: true
analyses:
  - type: force_closure
  - type: allocate
    name: hold
    squeeze: 0.0
    # the wrench the fingers apply to hold the block against gravity (g along -y),
    # with a 1 Hz sway of the horizontal force and the moment
    wrench: {t_final: 2.0, dt: 0.001, offset: [0.0, 9.81, 0.0], amplitude: [0.5, 0.0, 0.1],
             frequency: 1.0}
sweep:
  parameters:
    - {path: "analyses[1].squeeze", values: [0.0, 10.0]}
