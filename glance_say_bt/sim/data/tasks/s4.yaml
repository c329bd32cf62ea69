# S4: complicated scenes with occlusion and overlap: a target under a lid or a box, a cup
# inside a bowl, a stack on the target, so the planner must insert intermediate actions
# (lift the lid, move the box, take the cup out, unstack). The user glances at what they
# can see: the lid over a hidden block, the box on a cup.
name: s4
description: occlusion and overlap; the planner must insert intermediate actions
tasks:
  - id: block_under_lid
    scene: covered
    description: the red block is hidden under the lid
    steps:
      - say: pick up the red block under the lid
        glance: lid
        expect:
          - {held: red_block}
      - say: put it on the green block
        glance: [red_block, green_block]
        expect:
          - {on: [red_block, green_block]}
  - id: pour_cup_under_box
    scene: cup_under_box
    description: a tea box lies on the cup's rim
    steps:
      - say: pour the cup into the bowl
        glance: [box, bowl]
        expect:
          - {in: [beads(cup), bowl], share: 0.8}
          - {condition: "not on(box, cup)"}
  - id: cup_in_bowl
    scene: nested
    description: the cup stands inside the bowl
    steps:
      - say: pour the cup into the small bowl
        glance: [cup, small_bowl]
        expect:
          - {in: [beads(cup), small_bowl], share: 0.8}
      - say: put the block in the bowl
        glance: [block, bowl]
        expect:
          - {in: [block, bowl]}
  - id: box_under_block
    scene: stack
    description: a block stands on the box to be picked
    steps:
      - say: pick up the box
        glance: box
        expect:
          - {held: box}
  - id: random_stacks_unstack
    scene: random_stacks
    description: a block on the box, a box lying on the cup, at random
    steps:
      - say: pick up the cup
        glance: lid_box
        expect:
          - {held: cup}
      # a glance picks objects, not free table: the user names the table
      - say: put it down on the table
        glance: [cup, table]
        expect:
          - {on: [cup, table]}
          - {hand_empty: true}
  - id: random_nested_pour
    scene: random_nested
    description: the cup in the bowl, a block in the small bowl, a block on the box, at random
    steps:
      - say: pour the cup into the small bowl
        glance: [cup, small_bowl]
        expect:
          - {in: [beads(cup), small_bowl], share: 0.8}
      - say: pick up the box
        glance: box
        expect:
          - {held: box}
