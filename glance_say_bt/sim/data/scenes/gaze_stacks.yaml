# Look-alikes for the gaze-dependent S4 suite (s4_gaze; load_scene("gaze_stacks", seed=k) for
# another layout): a block on one of two tea boxes, a third box lying on one of two cups, a
# can, at random.
name: gaze_stacks
description: a block on one of two boxes, a box on one of two cups, a can, at random
seed: 0
objects:
  - {id: block, class: block, colour: yellow, on: box_a}
  - {id: lid_box, class: box, colour: white, on: cup_a}
random:
  region: {x: [0.30, 0.65], y: [-0.32, 0.32]}
  spacing_m: 0.05
  yaw_deg: [-90, 90]
  objects:
    - {id: box_a, class: box, colour: brown}
    - {id: box_b, class: box, colour: brown}
    - {id: cup_a, class: cup, colour: blue, spheres: 4}
    - {id: cup_b, class: cup, colour: red}
    - {id: can, class: can, colour: grey}
