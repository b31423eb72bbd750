name: liver
description: >
  Liver-like organ surface (180 x 120 x 50 mm, thick right lobe tapering to the
  left) with five fiducial markers glued on its anterior surface and a green
  lesion-like patch on the dome. Phantom frame:
  z up, out of the organ; the dome top is at z = 0. Mesh made by make_liver.py.
meshes:
  - name: liver
    file: liver.stl
    tissue: {name: liver, stiffness: 800.0, color: [150, 60, 50],
             optics: {roughness: 0.08, texture: {kind: parenchyma, scale_mm: 2.5, contrast: 0.3}}}
markers:
  points:
    # Surface heights from make_liver.py, raised 0.3 mm so the discs sit on the tissue.
    - {name: F1, position_mm: [-35, -20, -1.33], radius_mm: 3.5}
    - {name: F2, position_mm: [30, -25, -7.95], radius_mm: 3.5}
    - {name: F3, position_mm: [35, 20, -7.97], radius_mm: 3.5}
    - {name: F4, position_mm: [-30, 25, -2.03], radius_mm: 3.5}
    - {name: F5, position_mm: [0, 0, -1.11], radius_mm: 3.5}
  patches:
    # A lesion-like target on the dome, flat, 0.3 mm above the highest tissue under it
    # (heights from make_liver.surface_height).
    - name: lesion
      vertices_mm: [[-26, 3, 0.3], [-11, 1, 0.3], [-9, 14, 0.3], [-24, 16, 0.3]]
      color: [40, 120, 40]
