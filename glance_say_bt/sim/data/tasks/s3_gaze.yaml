# S3, gaze-dependent variant: the paper's S3 steps on tables with look-alikes (two cups, two
# bowls, two blocks, two mugs, ...), said the paper's way: pointing words ("put this there",
# "pick that one up", "pour it into that bowl") and class names of which several stand on
# the table. The words alone never say which object: the glance must. s3.yaml is the
# "named" variant (unique objects named). glance: [target] or [target, destination].
name: s3_gaze
description: S3 with look-alikes; pointing words and shared class names, so the glance decides
tasks:
  - id: pour_this_cup_put_plate
    scene: gaze_table_a
    steps:
      - say: pour this cup into that bowl
        glance: [cup_b, bowl_a]
        expect:
          - {in: [beads(cup_b), bowl_a], share: 0.8}
      - say: put that cup on the plate
        glance: [cup_b, plate]
        expect:
          - {on: [cup_b, plate]}
  - id: pick_that_one_put_in_bowl
    scene: gaze_table_a
    steps:
      - say: pick that one up
        glance: block_b
        expect:
          - {held: block_b}
      - say: put it in that bowl
        glance: [block_b, bowl_b]
        expect:
          - {in: [block_b, bowl_b]}
  - id: put_this_there_pour
    scene: gaze_table_a
    steps:
      - say: put this there
        glance: [block_a, plate]
        expect:
          - {on: [block_a, plate]}
          - {hand_empty: true}
      - say: pour the cup into the bowl
        glance: [cup_a, bowl_b]
        expect:
          - {in: [beads(cup_a), bowl_b], share: 0.8}
  - id: swap_this_cup_that_block
    scene: gaze_table_a
    steps:
      - say: swap this cup and that block
        glance: [cup_a, block_b]
        expect:
          - {swapped: [cup_a, block_b]}
      - say: pick up the block
        glance: block_a
        expect:
          - {held: block_a}
  - id: pour_into_that_small_bowl_mug_there
    scene: gaze_table_b
    steps:
      - say: pour the cup into that small bowl
        glance: [cup, small_bowl_b]
        expect:
          - {in: [beads(cup), small_bowl_b], share: 0.8}
      - say: pick that mug up
        glance: mug_a
        expect:
          - {held: mug_a}
      - say: put it there
        glance: [mug_a, plate]
        expect:
          - {on: [mug_a, plate]}
  - id: swap_the_mugs_box_there
    scene: gaze_table_b
    steps:
      - say: swap this mug and that box
        glance: [mug_b, box_a]
        expect:
          - {swapped: [mug_b, box_a]}
      - say: pick up the box
        glance: box_b
        expect:
          - {held: box_b}
      - say: put it there
        glance: [box_b, plate]
        expect:
          - {on: [box_b, plate]}
  - id: pick_this_cup_pour_it
    scene: gaze_table_a
    steps:
      - say: pick up this cup
        glance: cup_a
        expect:
          - {held: cup_a}
      - say: pour it into that bowl
        glance: [cup_a, bowl_b]
        expect:
          - {in: [beads(cup_a), bowl_b], share: 0.8}
