name: needle_gel
description: >
  A gel block (120 x 120 x 140 mm, top face at z = 0) for needle insertion, holding a
  5 mm spherical target (a stiffer, hypoechoic inclusion) centred at
  (12, -9, -80) mm: 80 mm deep and 15 mm off the vertical through the entry point.
  Phantom frame: z up, out of the gel. A needle entering at the origin along -z has
  its tip frame at cTo = {t_mm: [0, 0, 0], thetau_deg: [180, 0, 0]}; the target is
  then at (12, 9, 80) mm in the tip frame.
meshes:
  - name: gel
    primitive: {type: box, extents_mm: [120, 120, 140]}
    pose: {t_mm: [0, 0, -70]}
    tissue: {name: gel, stiffness: 2000.0, color: [225, 215, 200], echogenicity: 1.0,
             scatterer_density: 10.0, attenuation: 0.5, impedance: 1.55}
  - name: target
    primitive: {type: sphere, radius_mm: 2.5}
    pose: {t_mm: [12, -9, -80]}
    tissue: {name: inclusion, stiffness: 5000.0, color: [150, 120, 110], echogenicity: 0.15,
             scatterer_density: 10.0, attenuation: 0.7, impedance: 1.65}
markers:
  points:
    - {name: target, position_mm: [12, -9, -80], radius_mm: 2.5}
