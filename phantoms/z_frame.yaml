name: z_frame
description: >
  An MRI Z-frame (seven fiducial rods, as in the Z-frame of DiMaio et al. 2007
  and Tokuda's prostate robot): three Z's on three faces of a 60 mm cube that
  share their corner rods. The phantom frame is the fiducial frame: its origin
  at the cube's centre, the four corner rods z1, z3, z5, z7 along its z (60 mm
  long), the diagonals z2 (face x = -30 mm, y = z), z4 (face y = +30 mm, x = z)
  and z6 (face x = +30 mm, y = -z) at 45 deg, stopping 2 mm short of the corner
  rods (z within +-28 mm). Rods 2 mm across, filled with contrast (CT number
  2000), set in three 6 mm acrylic side plates (CT number 120) that stand on
  an acrylic mounting plate (z = -33 … -36 mm), which the robot holds. A slice
  normal to z at height h cuts the seven rods in seven points; the diagonals'
  points slide by h along the faces. The rods come after the plates: where
  meshes overlap, the later one fills the slice.
meshes:
  - name: plate_left
    primitive: {type: box, extents_mm: [6, 68, 63]}
    pose: {t_mm: [-30, 0, -1.5]}
    tissue: &acrylic {name: acrylic, ct_number: 120.0, color: [210, 225, 240]}
  - name: plate_top
    primitive: {type: box, extents_mm: [68, 6, 63]}
    pose: {t_mm: [0, 30, -1.5]}
    tissue: *acrylic
  - name: plate_right
    primitive: {type: box, extents_mm: [6, 68, 63]}
    pose: {t_mm: [30, 0, -1.5]}
    tissue: *acrylic
  - name: mount
    primitive: {type: box, extents_mm: [80, 80, 3]}
    pose: {t_mm: [0, 0, -34.5]}
    tissue: *acrylic
  # A cylinder primitive lies along its own z, centred on its pose.
  - name: z1
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [-30, -30, 0]}
    tissue: &rod {name: contrast_rod, ct_number: 2000.0, color: [235, 235, 240]}
  - name: z2
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 79.196}
    pose: {t_mm: [-30, 0, 0], thetau_deg: [-45, 0, 0]}
    tissue: *rod
  - name: z3
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [-30, 30, 0]}
    tissue: *rod
  - name: z4
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 79.196}
    pose: {t_mm: [0, 30, 0], thetau_deg: [0, 45, 0]}
    tissue: *rod
  - name: z5
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [30, 30, 0]}
    tissue: *rod
  - name: z6
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 79.196}
    pose: {t_mm: [30, 0, 0], thetau_deg: [45, 0, 0]}
    tissue: *rod
  - name: z7
    primitive: {type: cylinder, radius_mm: 1.0, height_mm: 60.0}
    pose: {t_mm: [30, -30, 0]}
    tissue: *rod
