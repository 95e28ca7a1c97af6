# A batch over the friction coefficient and the internal force for one grasp: the
# planar two-finger hand of Section 5.3.3 holding its 1 kg block while the asked-for
# wrench sways.  10 x 10 = 100 jobs; each allocates forces for 500 ticks and reports
# the smallest cone margin and the ticks with no admissible forces (low mu, no squeeze).
#   gforce batch problems/friction_sweep.yaml --workers 2
name: friction_sweep
hand:
  fingers:
    - {name: right, base: {position: [1.0, 0.0]}, planar: {lengths: [1.0, 1.0]}}
    - {name: left, base: {position: [-1.0, 0.0]}, planar: {lengths: [1.0, 1.0], axes: [1, -1]}}
object:
  mass: 1.0
  planar: true
  shape: {type: box, size: [2.0, 2.0]}
  pose: {position: [0.0, 1.2]}
contacts:
  - {model: point, mu: 0.5, point: [1.0, 0.0], normal: [1.0, 0.0]}
  - {model: point, mu: 0.5, point: [-1.0, 0.0], normal: [-1.0, 0.0]}
configuration: {q: [0.8, 1.5, 2.3, 1.5], ik: true}
analyses:
  - type: force_closure
  - type: allocate
    name: hold
    objective: track
    squeeze: 0.0
    f_max: 60.0
    wrench: {t_final: 0.5, dt: 0.001, offset: [0.0, 9.81, 0.0], amplitude: [2.0, 1.0, 0.5],
             frequency: 2.0}
sweep:
  mode: grid
  parameters:
    - {path: "contacts[*].mu", linspace: [0.1, 1.0, 10]}
    - {path: "analyses[1].squeeze", linspace: [0.0, 18.0, 10]}
