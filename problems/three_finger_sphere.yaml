# A spatial hand of three fingers around a 40 mm ball (0.2 kg) whose centre is 90 mm
# above the palm, under gravity (z up).  The fingers touch 20 degrees below the equator
# at azimuths 0, 120 and 240 degrees; their bases sit on a 70 mm circle, each turned so
# that its x axis points away from the ball.  The joints follow by inverse kinematics.
#
# Two cases: fingers of three joints (abduction + two flexion joints: J_h is square,
# Theorem 5.1) and of four joints (a redundant hand, J_h onto: Theorem 5.2).  The ball
# follows a small circle while rocking, with a 2 N squeeze.
name: three_finger_sphere
hand:
  fingers:
    - &finger
      name: f0
      base: {position: [0.07, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
      spatial: &three_joints
        joints:
          - {axis: [0, 0, 1], point: [0, 0, 0]}          # abduction
          - {axis: [0, 1, 0], point: [0, 0, 0.02]}       # flexion
          - {axis: [0, 1, 0], point: [0, 0, 0.069]}      # flexion
        home: {position: [0, 0, 0.111]}
        links:
          - {mass: 0.01, inertia: [1.0e-6, 1.0e-6, 1.0e-6], com: [0, 0, 0.01]}
          - {mass: 0.03, inertia: [6.0e-6, 6.0e-6, 1.0e-6], com: [0, 0, 0.0445]}
          - {mass: 0.03, inertia: [4.4e-6, 4.4e-6, 1.0e-6], com: [0, 0, 0.09]}
    - <<: *finger
      name: f1
      base: {position: [-0.035, 0.06062177826491071, 0.0], rpy: [0.0, 0.0, 2.0943951023931953]}
    - <<: *finger
      name: f2
      base: {position: [-0.035, -0.06062177826491069, 0.0], rpy: [0.0, 0.0, 4.1887902047863905]}
object:
  mass: 0.2
  shape: {type: sphere, radius: 0.04}          # inertia: the solid ball's 2/5 m r^2
  pose: {position: [0.0, 0.0, 0.09]}
contacts:
  - {model: point, mu: 0.8, point: [0.037587704831436336, 0.0, -0.01368080573302675]}
  - {model: point, mu: 0.8, point: [-0.01879385241571816, 0.03255190725397495, -0.01368080573302675]}
  - {model: point, mu: 0.8, point: [-0.018793852415718185, -0.032551907253974936, -0.01368080573302675]}
configuration:
  q: [0.0, -0.6, 1.4, 0.0, -0.6, 1.4, 0.0, -0.6, 1.4]
  ik: true
tasks:
  wrench: {space: wrench, weights: [1.0, 1.0, 3.0, 0.05, 0.05, 0.05]}
  twist: {space: twist, weights: [0.1, 0.1, 0.1, 1.0, 1.0, 1.0]}
trajectories:
  rock: {type: spatial_circle, center: [0.0, 0.0, 0.09], radius: 0.005,
         tilt: [0.05, 0.05, 0.0], omega: 2.0}
controllers:
  coordinated:
    law: thm5.1
    gains: {omega: 10.0, zeta: 1.0}
    squeeze: 2.0
simulation:
  t_final: 1.0
  dt: 0.001
  gravity: [0.0, 0.0, -9.81]
  frames: 15
analyses:
  - type: force_closure
  - {type: quality, wrench_task: wrench, twist_task: twist}
  - type: allocate
    name: hold
    squeeze: 2.0
    wrench: {t_final: 0.5, dt: 0.002, offset: [0.0, 0.0, 1.962, 0.0, 0.0, 0.0],
             amplitude: [0.5, 0.5, 0.0, 0.0, 0.0, 0.01], frequency: 1.5}
  - {type: simulate, name: track, trajectory: rock, controller: coordinated}
sweep:
  cases:
    - {controllers.coordinated.law: thm5.1}
    - controllers.coordinated.law: thm5.2
      controllers.coordinated.null_space: [100.0, 20.0]   # posture: the internal motions
      configuration.q: [0.0, -0.5, 0.6, 0.6, 0.0, -0.5, 0.6, 0.6, 0.0, -0.5, 0.6, 0.6]
      hand.fingers[*].spatial:
        joints:
          - {axis: [0, 0, 1], point: [0, 0, 0]}          # abduction
          - {axis: [0, 1, 0], point: [0, 0, 0.02]}       # three flexion joints
          - {axis: [0, 1, 0], point: [0, 0, 0.056]}
          - {axis: [0, 1, 0], point: [0, 0, 0.089]}
        home: {position: [0, 0, 0.115]}
        links:
          - {mass: 0.01, inertia: [1.0e-6, 1.0e-6, 1.0e-6], com: [0, 0, 0.01]}
          - {mass: 0.02, inertia: [2.2e-6, 2.2e-6, 1.0e-6], com: [0, 0, 0.038]}
          - {mass: 0.02, inertia: [1.8e-6, 1.8e-6, 1.0e-6], com: [0, 0, 0.0725]}
          - {mass: 0.02, inertia: [1.1e-6, 1.1e-6, 1.0e-6], com: [0, 0, 0.102]}
