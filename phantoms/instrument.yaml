name: instrument
description: >
  The distal end of a laparoscopic grasper (10 mm shaft, two jaws) with a
  30 x 30 mm marker plate clipped behind the jaws: four black dots on a 24 mm
  square, seen by a laparoscope. Phantom frame: origin at the centre of the
  plate's face, z out of the face, x along the shaft towards the jaw tip (the
  tip is at x = 40 mm); the shaft runs along -x to x = -200 mm, where the robot
  holds it.
meshes:
  - name: shaft
    # trimesh cylinders lie along z: turned 90° about y to lie along x.
    primitive: {type: cylinder, radius_mm: 5, height_mm: 185}
    pose: {t_mm: [-107.5, 0, -8], thetau_deg: [0, 90, 0]}
    tissue: {name: steel, stiffness: 2.0e+8, color: [150, 155, 165]}
  - name: plate
    primitive: {type: box, extents_mm: [30, 30, 3]}
    pose: {t_mm: [0, 0, -1.55]}
    tissue: {name: plastic, stiffness: 3.0e+9, color: [235, 235, 225]}
  - name: jaw_upper
    primitive: {type: box, extents_mm: [25, 6, 3]}
    pose: {t_mm: [27.5, 0, -5.5], thetau_deg: [0, -8, 0]}
    tissue: {name: steel, stiffness: 2.0e+8, color: [110, 115, 125]}
  - name: jaw_lower
    primitive: {type: box, extents_mm: [25, 6, 3]}
    pose: {t_mm: [27.5, 0, -10.5], thetau_deg: [0, 8, 0]}
    tissue: {name: steel, stiffness: 2.0e+8, color: [110, 115, 125]}
markers:
  points:
    # On the plate's face, 0.05 mm above it (as the dots of planar_4dots).
    - {name: M1, position_mm: [-12, -12, 0], radius_mm: 2}
    - {name: M2, position_mm: [12, -12, 0], radius_mm: 2}
    - {name: M3, position_mm: [12, 12, 0], radius_mm: 2}
    - {name: M4, position_mm: [-12, 12, 0], radius_mm: 2}
