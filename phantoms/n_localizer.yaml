name: n_localizer
description: >
  A CT N-localizer (the Brown-Roberts-Wells frame's nine rods, as in the
  RCM-PAKY registration of Masamune et al. 2001): three N's on three faces of
  a 70 mm box. The phantom frame is the fiducial frame: its origin at the
  box's centre, the parallel rods along its z (60 mm long), 50 mm apart on
  each face; each N's diagonal runs from one parallel's bottom to the other's
  top (slope 60/50 in z), stopping 2 mm short of them (z within +-27.6 mm).
  N1 on the face x = -35 mm (n1a at y = -25, n1d, n1b at y = +25), N2 on
  y = +35 mm (n2a at x = -25, n2d, n2b at x = +25), N3 on x = +35 mm
  (n3a at y = +25, n3d, n3b at y = -25). A slice normal to z at height h cuts
  each diagonal at the fraction (h / 27.6 mm + 1) / 2 · 46/50 + 0.04 of the way
  between its N's two parallels (the distance-ratio method). Rods 2 mm across
  (CT number 2000), set in three 6 mm acrylic side plates (CT number 120) that
  stand on an acrylic mounting plate (z = -33 … -36 mm), which the robot
  holds. The rods come after the plates: where meshes overlap, the later one
  fills the slice.
meshes:
  - name: plate_left
    primitive: {type: box, extents_mm: [6, 60, 63]}
    pose: {t_mm: [-35, 0, -1.5]}
    tissue: &acrylic {name: acrylic, ct_number: 120.0, color: [210, 225, 240]}
  - name: plate_top
    primitive: {type: box, extents_mm: [60, 6, 63]}
    pose: {t_mm: [0, 35, -1.5]}
    tissue: *acrylic
  - name: plate_right
    primitive: {type: box, extents_mm: [6, 60, 63]}
    pose: {t_mm: [35, 0, -1.5]}
    tissue: *acrylic
  - name: mount
    primitive: {type: box, extents_mm: [90, 90, 3]}
    pose: {t_mm: [0, 0, -34.5]}
    tissue: *acrylic
  - name: n1a
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [-35, -25, 0]}
    tissue: &rod {name: contrast_rod, ct_number: 2000.0, color: [235, 235, 240]}
  - name: n1d
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 71.8543}
    pose: {t_mm: [-35, 0, 0], thetau_deg: [-39.8056, 0, 0]}
    tissue: *rod
  - name: n1b
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [-35, 25, 0]}
    tissue: *rod
  - name: n2a
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [-25, 35, 0]}
    tissue: *rod
  - name: n2d
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 71.8543}
    pose: {t_mm: [0, 35, 0], thetau_deg: [0, 39.8056, 0]}
    tissue: *rod
  - name: n2b
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [25, 35, 0]}
    tissue: *rod
  - name: n3a
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [35, 25, 0]}
    tissue: *rod
  - name: n3d
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 71.8543}
    pose: {t_mm: [35, 0, 0], thetau_deg: [39.8056, 0, 0]}
    tissue: *rod
  - name: n3b
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [35, -25, 0]}
    tissue: *rod
