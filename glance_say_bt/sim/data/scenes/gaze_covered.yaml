# Look-alikes for the gaze-dependent S4 suite (s4_gaze): two lids, each over a block (red,
# blue), and a green and a yellow block in the open: "the block under that lid" needs the
# glance to say which lid, "that block" which block.
name: gaze_covered
description: two lids over two blocks; two blocks in the open
objects:
  - {id: red_block, class: block, colour: red, at: [0.50, 0.08]}
  - {id: lid_a, class: lid, colour: blue, at: [0.50, 0.08], yaw_deg: 0}
  - {id: blue_block, class: block, colour: blue, at: [0.45, -0.14]}
  - {id: lid_b, class: lid, colour: blue, at: [0.45, -0.14], yaw_deg: 0}
  - {id: green_block, class: block, colour: green, at: [0.58, 0.25]}
  - {id: yellow_block, class: block, colour: yellow, at: [0.38, 0.24]}
