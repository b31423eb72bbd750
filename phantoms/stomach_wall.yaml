name: stomach_wall
description: >
  A 100 x 100 mm patch of stomach wall (pink mucosa, 10 mm thick slab) with a
  dark-red lesion of about 10 mm, the target tracked by template matching
  (Ott et al. 2011), and three small ink dots around it, for display only.
  Phantom frame: z up, out of the tissue; the mucosa surface is z = 0. A
  flexible endoscope typically looks at it from 30-60 mm.
meshes:
  - name: wall
    primitive: {type: box, extents_mm: [100, 100, 10]}
    pose: {t_mm: [0, 0, -5.05]}
    tissue: {name: stomach_mucosa, stiffness: 300.0, color: [215, 125, 120]}
markers:
  points:
    - {name: D1, position_mm: [-12, -8, 0], radius_mm: 1.2, color: [30, 30, 45]}
    - {name: D2, position_mm: [11, -10, 0], radius_mm: 1.2, color: [30, 30, 45]}
    - {name: D3, position_mm: [2, 13, 0], radius_mm: 1.2, color: [30, 30, 45]}
  patches:
    # Irregular (star-shaped about its vertex mean, as the renderer needs) so
    # that its second-order moments, hence its orientation, are well defined.
    - name: lesion
      vertices_mm: [[-5, -2.5, 0], [-2, -4.5, 0], [2.5, -4, 0], [5.5, -1, 0], [4, 3, 0],
                    [1, 5, 0], [-3, 4, 0], [-4.5, 1.5, 0]]
      color: [125, 30, 40]
      # Lit image: wet and textured like the mucosa around it, redder and more vascular.
      optics: {specular: 0.02, roughness: 0.06,
               texture: {kind: mucosa, scale_mm: 1.0, contrast: 0.3, vessel_density: 3.0,
                         vessel_color: [90, 15, 25]}}
