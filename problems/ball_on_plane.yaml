# A unit ball rolling without slipping or spinning on a plane (thesis §4.4, Ex. 4.4 and
# Algorithm 4.3, Figs. 4.13-4.15).  The Chow test (Algorithm 4.2) finds the rolling
# fields' brackets of rank 5 -- every contact configuration is reachable -- and
# Algorithm 4.3 rolls the ball from one configuration to another: straight to the
# target point on the plane (Step 1), closed plane figures that move the contact point
# on the ball (Lemma 4.1's square and the kite, Step 2), two latitude loops that turn
# the angle of contact (Step 3).  The path is checked by integrating eq. 4.18.
name: ball_on_plane
object:
  mass: 1.0
  shape: {type: sphere, radius: 1.0}
contacts:
  - {model: point, mu: 0.5, point: [0.0, 0.0, -1.0]}    # the plane under the ball
rolling:
  surface: {type: plane}
analyses:
  - type: chow
    at: {u_object: [0.2, 0.3], u_surface: [0.0, 0.0], psi: 0.4}
    depth: 3
  - type: rolling_plan
    name: algorithm_4_3
    start: {u_object: [0.2, 0.3], u_surface: [0.0, 0.0], psi: 0.4}
    target: {u_object: [-0.6, 2.0], u_surface: [2.0, 1.0], psi: -1.0}
