name: oct_ridge
description: >
  A tissue sample for partitioned camera / OCT servoing (lecture part 5, FEMTO-ST):
  a 20 x 20 x 4 mm block whose flat top is z = 0, with a sharp ridge along x on
  it (a 0.6 mm square bar turned 45° about x, its crest 0.42 mm above the top at
  y = 0), and four dots on a 10 mm square around it for a camera. An OCT B-scan
  across the ridge (its plane y-z, x its normal) sees the flat top as a line and
  the ridge as a peak. Phantom frame: z up, out of the sample; x along the crest.
meshes:
  - name: block
    primitive: {type: box, extents_mm: [20, 20, 4]}
    pose: {t_mm: [0, 0, -2]}
    tissue: {name: tissue, stiffness: 5000.0, color: [225, 185, 175]}
  - name: ridge
    primitive: {type: box, extents_mm: [20, 0.6, 0.6]}
    pose: {t_mm: [0, 0, 0], rpy_deg: [45, 0, 0]}
    tissue: {name: tissue, stiffness: 5000.0, color: [215, 170, 160]}
markers:
  points:
    # 0.05 mm above the top, as the dots of planar_4dots.
    - {name: D1, position_mm: [-5, -5, 0.05], radius_mm: 0.6}
    - {name: D2, position_mm: [5, -5, 0.05], radius_mm: 0.6}
    - {name: D3, position_mm: [5, 5, 0.05], radius_mm: 0.6}
    - {name: D4, position_mm: [-5, 5, 0.05], radius_mm: 0.6}
