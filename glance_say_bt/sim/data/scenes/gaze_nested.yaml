# Look-alikes for the gaze-dependent S4 suite (s4_gaze): a red cup with beads standing in a
# blue bowl, a white cup with beads beside, an empty green bowl, two small bowls, a block.
name: gaze_nested
description: a cup with beads in a bowl; a second cup; a second bowl; two small bowls; a block
objects:
  - {id: bowl_a, class: bowl, colour: blue, at: [0.50, -0.10]}
  - {id: cup_a, class: cup, colour: red, in: bowl_a, spheres: 4}
  - {id: cup_b, class: cup, colour: white, at: [0.36, -0.24], spheres: 4}
  - {id: bowl_b, class: bowl, colour: green, at: [0.60, 0.22]}
  - {id: small_bowl_a, class: small_bowl, colour: yellow, at: [0.45, 0.15]}
  - {id: small_bowl_b, class: small_bowl, colour: blue, at: [0.62, -0.26]}
  - {id: block, class: block, colour: green, at: [0.36, 0.02]}
