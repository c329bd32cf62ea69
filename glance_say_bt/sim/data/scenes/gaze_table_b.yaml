# Look-alikes for the gaze-dependent S3 suite (s3_gaze; load_scene("gaze_table_b", seed=k)
# for another layout): a cup with beads, two mugs, two small bowls, two tea boxes and a
# plate, at random.
name: gaze_table_b
description: a cup with beads, two mugs, two small bowls, two boxes and a plate, at random
seed: 0
random:
  region: {x: [0.30, 0.66], y: [-0.34, 0.34]}
  spacing_m: 0.04
  yaw_deg: [-90, 90]
  objects:
    - {id: plate, class: plate, colour: white}
    - {id: small_bowl_a, class: small_bowl, colour: yellow}
    - {id: small_bowl_b, class: small_bowl, colour: blue}
    - {id: cup, class: cup, colour: red, spheres: 6}
    - {id: mug_a, class: mug, colour: white}
    - {id: mug_b, class: mug, colour: blue}
    - {id: box_a, class: box, colour: brown}
    - {id: box_b, class: box, colour: white}
