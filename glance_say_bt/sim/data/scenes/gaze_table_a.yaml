# Look-alikes for the gaze-dependent S3 suite (s3_gaze; load_scene("gaze_table_a", seed=k)
# for another layout): two cups with beads, two bowls, two blocks, a plate and a bottle, at
# random. Every class but the plate and the bottle is on the table twice, so "this cup" or
# "that bowl" needs the glance to say which.
name: gaze_table_a
description: two cups with beads, two bowls, two blocks, a plate and a bottle, at random
seed: 0
random:
  region: {x: [0.30, 0.66], y: [-0.34, 0.34]}
  spacing_m: 0.04
  yaw_deg: [-90, 90]
  objects:
    - {id: plate, class: plate, colour: white}
    - {id: bowl_a, class: bowl, colour: blue}
    - {id: bowl_b, class: bowl, colour: green}
    - {id: cup_a, class: cup, colour: red, spheres: 6}
    - {id: cup_b, class: cup, colour: white, spheres: 6}
    - {id: block_a, class: block, colour: yellow}
    - {id: block_b, class: block, colour: red}
    - {id: bottle, class: bottle, colour: green}
