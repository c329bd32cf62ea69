# Look-alikes for the gaze-dependent S4 suite (s4_gaze): a red cup with beads under a tea
# box, a white cup with beads in the open, and two bowls: "that bowl" needs the glance.
name: gaze_cup_under_box
description: a tea box on a red cup with beads; a white cup with beads; two bowls
objects:
  - {id: cup_a, class: cup, colour: red, at: [0.45, -0.12], spheres: 6}
  - {id: box, class: box, colour: brown, on: cup_a}
  - {id: cup_b, class: cup, colour: white, at: [0.58, 0.04], spheres: 6}
  - {id: bowl_a, class: bowl, colour: blue, at: [0.42, 0.17]}
  - {id: bowl_b, class: bowl, colour: green, at: [0.62, -0.20]}
