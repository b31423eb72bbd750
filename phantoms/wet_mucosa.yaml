name: wet_mucosa
description: >
  A gently curved fold of wet mucosa: a cylinder of 60 mm radius lying along y, its crest at z = 0,
  with four ink dots along the crest (x = ±2.5 mm, y = ±8 mm), for the specular-highlight scenario.
  Wet (F0 0.02, roughness 0.06): the tip light makes a small saturated highlight where the surface
  normal bisects the light and view directions, which slides along the crest as the tip moves.
  Phantom frame: z up, out of the tissue; the crest is the line x = 0, z = 0.
meshes:
  - name: fold
    primitive: {type: cylinder, radius_mm: 60, height_mm: 120}
    pose: {t_mm: [0, 0, -60], rpy_deg: [90, 0, 0]}
    tissue: {name: gastric_mucosa, stiffness: 300.0, color: [215, 125, 120],
             optics: {specular: 0.02, roughness: 0.06}}
markers:
  points:
    # 0.05 mm under the crest's height: the surface is 0.05 mm lower 2.5 mm off the crest.
    - {name: D1, position_mm: [-2.5, -8, -0.03], radius_mm: 1.2, color: [30, 30, 45]}
    - {name: D2, position_mm: [2.5, -8, -0.03], radius_mm: 1.2, color: [30, 30, 45]}
    - {name: D3, position_mm: [2.5, 8, -0.03], radius_mm: 1.2, color: [30, 30, 45]}
    - {name: D4, position_mm: [-2.5, 8, -0.03], radius_mm: 1.2, color: [30, 30, 45]}
