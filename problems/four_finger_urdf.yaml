# A realistic hand from a URDF file: four fingers, sixteen joints (dimensions of the
# Allegro Hand v4, see hands/four_finger_hand.urdf), holding a 90 mm ball in a
# four-finger precision grasp.  Each fingertip is a 12 mm sphere whose centre is the
# fingertip link's origin; the contacts sit where the fingertips are at q, with
# normals radial from the object's centre.
name: four_finger_urdf
hand:
  urdf:
    file: hands/four_finger_hand.urdf
    palm: palm_link
    fingertips:
      - {link: link_3.0_tip, name: index, tip: {shape: sphere, radius: 0.012}}
      - {link: link_7.0_tip, name: middle, tip: {shape: sphere, radius: 0.012}}
      - {link: link_11.0_tip, name: ring, tip: {shape: sphere, radius: 0.012}}
      - {link: link_15.0_tip, name: thumb, tip: {shape: sphere, radius: 0.012}}
object:
  mass: 0.1
  inertia: 4.356e-05                  # a solid ball of 33 mm radius: 2/5 m r^2
  pose: {position: [0.1017, 0.0016, 0.0248]}
contacts:
  - {model: soft, mu: 0.6, gamma: 0.005, at: fingertip}
  - {model: soft, mu: 0.6, gamma: 0.005, at: fingertip}
  - {model: soft, mu: 0.6, gamma: 0.005, at: fingertip}
  - {model: soft, mu: 0.6, gamma: 0.005, at: fingertip}
configuration:
  q: [0.0077, 0.9331, 0.777, 0.5269, -0.0149, 0.6421, 0.6007, 0.4594,
      0.0236, 0.9371, 0.7784, 0.5269, 1.3327, 0.6689, 0.5554, 0.616]
tasks:
  wrench: {space: wrench, weights: [2.0, 2.0, 2.0, 0.05, 0.05, 0.05]}
  twist: {space: twist, weights: [0.05, 0.05, 0.05, 1.0, 1.0, 1.0]}
analyses:
  - type: force_closure
  - type: quality
    wrench_task: wrench
    twist_task: twist
    with_cones: true   # the certified bracket of eq. 4.11 with the soft-finger cones
    rtol: 0.01         # (~1 s: checked SDPs over the cells of its near-equal minima)
  - type: allocate
    name: hold
    objective: track
    squeeze: 2.0
    f_max: 15.0
    # hold the ball against gravity (palm frame z up: 0.981 N along +z) while a
    # 0.3 N sideways push comes and goes
    wrench: {t_final: 1.0, dt: 0.002, offset: [0.0, 0.0, 0.981, 0.0, 0.0, 0.0],
             amplitude: [0.3, 0.0, 0.0, 0.0, 0.0, 0.0], frequency: 1.0}
