# The thesis' Example 4.3 (Fig. 4.7): where should the two-finger hand hold a peg for a
# planar peg-in-hole task?  Algorithm 4.1 maximises PM = mu_t^0.5 mu_w^0.5 over the
# object's height (the fingers follow by inverse kinematics, elbows outward), with the
# task ellipsoids of Ex. 4.3: Sigma = diag(4, 5, 2), Delta = diag(0.8, 0.7, 0.02).
# The optimum is at theta_11 = q[0] ~ 0.47 rad (object height 2 sin theta_11).
name: peg_in_hole_grasp
hand:
  fingers:
    - {name: right, base: {position: [1.0, 0.0]}, planar: {lengths: [1.0, 1.0]}}
    - {name: left, base: {position: [-1.0, 0.0]}, planar: {lengths: [1.0, 1.0], axes: [1, -1]}}
object:
  mass: 1.0
  planar: true
  shape: {type: box, size: [2.0, 2.0]}
  pose: {position: [0.0, 1.4142135623730951]}    # theta_11 = pi / 4
contacts:
  - {model: point, mu: 0.5, point: [1.0, 0.0], normal: [1.0, 0.0]}
  - {model: point, mu: 0.5, point: [-1.0, 0.0], normal: [-1.0, 0.0]}
configuration: {q: [0.8, 1.5, 2.3, 1.5], ik: true}
tasks:
  peg_wrench: {space: wrench, weights: [4.0, 5.0, 2.0]}
  peg_twist: {space: twist, weights: [0.8, 0.7, 0.02]}
analyses:
  - type: quality
    name: quality_at_pi_4
    wrench_task: peg_wrench
    twist_task: peg_twist
    measures: [mu_t, mu_w, pm]
  - type: plan_grasp
    parameters:
      - {path: "object.pose.position[1]", bounds: [0.2, 1.98], name: object_height}
    wrench_task: peg_wrench
    twist_task: peg_twist
    gamma: 0.5
    n_sweep: 179
