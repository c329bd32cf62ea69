# S4, gaze-dependent variant: occlusion and overlap among look-alikes (two lids over two
# blocks, two cups and two bowls, two boxes), said with pointing words and shared class
# names; the planner still inserts the intermediate actions. s4.yaml is the "named" variant.
name: s4_gaze
description: S4 with look-alikes; pointing words and shared class names, so the glance decides
tasks:
  - id: block_under_that_lid
    scene: gaze_covered
    description: two lids, a block under each; the user glances at one
    steps:
      - say: pick up the block under that lid
        glance: lid_b
        expect:
          - {held: blue_block}
      - say: put it on that block
        glance: [blue_block, green_block]
        expect:
          - {on: [blue_block, green_block]}
  - id: pour_cup_under_box_that_bowl
    scene: gaze_cup_under_box
    description: a box on one of two cups, two bowls
    steps:
      - say: pour the cup under the box into that bowl
        glance: [box, bowl_b]
        expect:
          - {in: [beads(cup_a), bowl_b], share: 0.8}
          - {condition: "not on(box, cup_a)"}
  - id: this_cup_in_a_bowl
    scene: gaze_nested
    description: one of two cups stands in one of two bowls
    steps:
      - say: pour this cup into that small bowl
        glance: [cup_a, small_bowl_b]
        expect:
          - {in: [beads(cup_a), small_bowl_b], share: 0.8}
      - say: put the block in that bowl
        glance: [block, bowl_a]
        expect:
          - {in: [block, bowl_a]}
  - id: pick_that_box
    scene: gaze_stacks
    description: a block on one of two look-alike boxes
    steps:
      - say: pick that box up
        glance: box_a
        expect:
          - {held: box_a}
  - id: cup_under_that_box
    scene: gaze_stacks
    description: a box lying on one of two cups
    steps:
      - say: pick up the cup under that box
        glance: lid_box
        expect:
          - {held: cup_a}
