# A spatial hand of three fingers (abduction + two flexion joints each, so J_h is
# square: the setting of Theorem 5.1) around a 40 mm ball whose centre is 90 mm above
# the palm.  The fingers touch 20 degrees below the equator at azimuths 0, 120 and
# 240 degrees; their bases sit on a 70 mm circle, rotated so that each finger's x axis
# points away from the ball.  The fingers' joints follow by inverse kinematics.
name: three_finger_sphere
hand:
  fingers:
    - &finger
      name: f0
      base: {position: [0.07, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
      spatial:
        joints:
          - {axis: [0, 0, 1], point: [0, 0, 0]}          # abduction
          - {axis: [0, 1, 0], point: [0, 0, 0.02]}       # flexion
          - {axis: [0, 1, 0], point: [0, 0, 0.069]}      # flexion
        home: {position: [0, 0, 0.111]}
        links:
          - {mass: 0.01, inertia: [1.0e-7, 1.0e-7, 1.0e-7], com: [0, 0, 0.01]}
          - {mass: 0.03, inertia: [6.0e-6, 6.0e-6, 1.0e-7], com: [0, 0, 0.0445]}
          - {mass: 0.03, inertia: [4.4e-6, 4.4e-6, 1.0e-7], com: [0, 0, 0.09]}
    - <<: *finger
      name: f1
      base: {position: [-0.035, 0.0606217782649107, 0.0], rpy: [0.0, 0.0, 2.0943951023931953]}
    - <<: *finger
      name: f2
      base: {position: [-0.035, -0.0606217782649107, 0.0], rpy: [0.0, 0.0, 4.1887902047863905]}
object:
  mass: 0.2
  shape: {type: sphere, radius: 0.04}
  pose: {position: [0.0, 0.0, 0.09]}
contacts:
  - {model: point, mu: 0.8, point: [0.037587704831436336, 0.0, -0.01368080573302675]}
  - {model: point, mu: 0.8, point: [-0.01879385241571817, 0.03255190725397495, -0.01368080573302675]}
  - {model: point, mu: 0.8, point: [-0.01879385241571817, -0.03255190725397495, -0.01368080573302675]}
configuration:
  q: [0.0, -0.6, 1.4, 0.0, -0.6, 1.4, 0.0, -0.6, 1.4]
  ik: true
tasks:
  wrench: {space: wrench, weights: [1.0, 1.0, 3.0, 0.05, 0.05, 0.05]}
  twist: {space: twist, weights: [0.1, 0.1, 0.1, 1.0, 1.0, 1.0]}
analyses:
  - type: force_closure
  - type: quality
    wrench_task: wrench
    twist_task: twist
  - type: allocate
    name: hold
    squeeze: 3.0
    wrench: {t_final: 1.0, dt: 0.002, offset: [0.0, 0.0, 1.962, 0.0, 0.0, 0.0],
             amplitude: [0.5, 0.5, 0.0, 0.0, 0.0, 0.01], frequency: 1.5}
