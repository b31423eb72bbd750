name: gel_box
description: >
  A gel box (100 x 80 x 60 mm, skin = top face) with a spherical inclusion
  (7 mm radius, stiffer and hyperechoic) and an egg-shaped one (20 x 13 x 13 mm,
  hypoechoic), both centred on the plane y = 0. Phantom frame: z up, out of the
  gel; the top face is z = 0. A probe at the top looks along -z
  (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]} presses 2 mm in).
meshes:
  - name: gel
    primitive: {type: box, extents_mm: [100, 80, 60]}
    pose: {t_mm: [0, 0, -30]}
    tissue: {name: gel, stiffness: 2000.0, color: [225, 215, 200], echogenicity: 1.0,
             scatterer_density: 10.0, attenuation: 0.5, impedance: 1.55}
  - name: sphere
    primitive: {type: sphere, radius_mm: 7}
    pose: {t_mm: [-12, 0, -22]}
    tissue: {name: stiff_inclusion, stiffness: 6000.0, color: [200, 200, 120], echogenicity: 2.5,
             scatterer_density: 10.0, attenuation: 0.7, impedance: 1.7}
  - name: egg
    file: egg.stl
    pose: {t_mm: [14, 0, -30], thetau_deg: [0, 0, 20]}
    tissue: {name: soft_inclusion, stiffness: 1200.0, color: [120, 160, 200], echogenicity: 0.35,
             scatterer_density: 10.0, attenuation: 0.4, impedance: 1.5}
