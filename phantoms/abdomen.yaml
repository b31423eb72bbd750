name: abdomen
description: >
  Abdominal ultrasound phantom: an abdominal wall (160 x 120 x 110 mm block,
  skin on top) holding a liver-like organ (20,480 faces, capsule 12 mm under the
  skin), a hyperechoic lesion (hemangioma-like, 7 mm radius, a capsule of higher impedance
  than the liver's: a bright rim where the beam meets it square), a hepatic vessel
  (anechoic lumen, 4.5 mm radius, along the phantom's y axis so that it crosses
  a transverse slice) and a calcification (2.5 mm radius) that shadows what lies
  under it. Phantom frame: z up, out of the skin; the skin is z = 0. A probe at
  the top looks along -z (e.g. cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}
  presses 2 mm in, its image plane the phantom's y = 0). Meshes listed outside-in:
  each one is painted over the ones before it in the label map.
  Mesh made by make_us_phantoms.py.
meshes:
  - name: wall
    primitive: {type: box, extents_mm: [160, 120, 110]}
    pose: {t_mm: [0, 0, -55]}
    tissue: {name: abdominal_wall, stiffness: 1500.0, color: [220, 190, 170], echogenicity: 0.4,
             scatterer_density: 10.0, attenuation: 0.6, impedance: 1.45}
  - name: liver
    file: abdomen_liver.stl
    tissue: {name: liver, stiffness: 800.0, color: [150, 60, 50], echogenicity: 1.0,
             scatterer_density: 10.0, attenuation: 0.5, impedance: 1.65}
  - name: vessel
    primitive: {type: cylinder, radius_mm: 4.5, height_mm: 90}
    pose: {t_mm: [-18, 0, -26], thetau_deg: [90, 0, 0]}
    tissue: {name: blood, stiffness: 800.0, color: [120, 20, 30], echogenicity: 0.0,
             scatterer_density: 10.0, attenuation: 0.15, impedance: 1.61}
  - name: lesion
    primitive: {type: sphere, radius_mm: 7}
    pose: {t_mm: [8, 0, -36]}
    tissue: {name: lesion, stiffness: 2500.0, color: [200, 200, 120], echogenicity: 2.2,
             scatterer_density: 10.0, attenuation: 0.7, impedance: 2.0}
  - name: calcification
    primitive: {type: sphere, radius_mm: 2.5}
    pose: {t_mm: [-4, 0, -21]}
    tissue: {name: calcification, stiffness: 20000.0, color: [250, 250, 250], echogenicity: 4.0,
             scatterer_density: 10.0, attenuation: 8.0, impedance: 5.0}
