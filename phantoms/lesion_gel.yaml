name: lesion_gel
description: >
  A gel box (100 x 80 x 60 mm, skin = top face at z = 0) holding one irregular,
  hypoechoic lesion (lesion.stl: about 24 x 18 x 14 mm, no symmetry plane or
  axis), centred 24 mm under the skin on the plane y = 0 and tilted. The target
  of 6-DOF guidance by section moments (scenarios/us_lesion_positioning.yaml).
  Phantom frame: z up, out of the gel. A probe at the top looks along -z
  (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]} presses 2 mm in).
meshes:
  - name: gel
    primitive: {type: box, extents_mm: [100, 80, 60]}
    pose: {t_mm: [0, 0, -30]}
    tissue: {name: gel, stiffness: 2000.0, color: [225, 215, 200], echogenicity: 1.0,
             scatterer_density: 10.0, attenuation: 0.5, impedance: 1.55}
  - name: lesion
    file: lesion.stl
    pose: {t_mm: [0, 0, -24], thetau_deg: [15, -10, 25]}
    tissue: {name: lesion, stiffness: 5000.0, color: [150, 120, 110], echogenicity: 0.4,
             scatterer_density: 10.0, attenuation: 0.7, impedance: 1.65}
