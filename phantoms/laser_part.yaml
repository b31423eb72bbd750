name: laser_part
description: >
  Paper 004's plastic part at the paper's scale: a 16 x 16 x 1.5 mm plate (the
  part, top face z = 0, an orange patch 'part' covering it, four black dots
  'P1'–'P4' 1.5 mm inside its corners) lying on a 200 x 200 mm platform whose
  top is 1.5 mm lower. 16 mm, not larger: seen from 123 mm with the spot on its
  centre (32 mm off axis) and turned 13.7°, its corners stay 50 px inside the
  image border. The laser spot falls on the plate or on the platform.
  Phantom frame: z up, out of the plate; a camera looking down is at
  rpy_deg [180, 0, ψ].
meshes:
  - name: platform
    primitive: {type: box, extents_mm: [200, 200, 10]}
    pose: {t_mm: [0, 0, -6.5]}
    tissue: {name: platform, stiffness: 5000.0, color: [150, 150, 160]}
  - name: plate
    primitive: {type: box, extents_mm: [16, 16, 1.5]}
    pose: {t_mm: [0, 0, -0.75]}
    tissue: {name: plate, stiffness: 5000.0, color: [90, 110, 170]}
markers:
  points:
    - {name: P1, position_mm: [-6.5, -6.5, 0.1], radius_mm: 1.0}
    - {name: P2, position_mm: [6.5, -6.5, 0.1], radius_mm: 1.0}
    - {name: P3, position_mm: [6.5, 6.5, 0.1], radius_mm: 1.0}
    - {name: P4, position_mm: [-6.5, 6.5, 0.1], radius_mm: 1.0}
  patches:
    - name: part
      vertices_mm: [[-8, -8, 0.02], [8, -8, 0.02], [8, 8, 0.02], [-8, 8, 0.02]]
      color: [230, 140, 40]
