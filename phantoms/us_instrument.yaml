name: us_instrument
description: >
  A surgical forceps inserted obliquely into a gel tank (80 x 80 x 60 mm, top
  face z = 0), for ultrasound guidance of an instrument (Vitrani et al. 2005,
  2007). Its shaft (5 mm, steel) comes down from the -y side at 18 deg; its two
  jaws (1 mm, steel), opened by 26 deg, run from the hinge at
  (-2, -14, -22) mm to their tips at (-7, 12, -29) and (5, 12, -33) mm.
  A transverse slice (the plane y = 0) cuts each jaw in one small ellipse, a
  bright echo with a shadow under it, 7 mm apart at 24-26 mm depth;
  moving the slice along y moves the two echoes apart (towards the tips) or
  together (towards the hinge). The probe at the top looks along -z
  (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}).
meshes:
  - name: tank
    primitive: {type: box, extents_mm: [80, 80, 60]}
    pose: {t_mm: [0, 0, -30]}
    tissue: {name: gel, stiffness: 1000.0, color: [200, 220, 235], echogenicity: 0.3,
             scatterer_density: 10.0, attenuation: 0.1, impedance: 1.5}
  # A cylinder primitive lies along its own z, centred on its pose: each mesh below is placed at
  # the midpoint of its segment, its z turned onto the segment (thetau computed from the end points).
  - name: shaft
    primitive: {type: cylinder, radius_mm: 2.5, height_mm: 25.3032}
    pose: {t_mm: [-2.25, -26.0, -18.0], thetau_deg: [-108.4077, 2.2585, 0.0]}
    tissue: {name: steel, color: [180, 180, 190], echogenicity: 4.0, attenuation: 20.0, impedance: 45.0}
  - name: jaw_a
    primitive: {type: cylinder, radius_mm: 0.5, height_mm: 27.3861}
    pose: {t_mm: [-4.5, -1.0, -25.5], thetau_deg: [-102.9235, -19.793, 0.0]}
    tissue: {name: steel, color: [180, 180, 190], echogenicity: 4.0, attenuation: 20.0, impedance: 45.0}
  - name: jaw_b
    primitive: {type: cylinder, radius_mm: 0.5, height_mm: 29.0861}
    pose: {t_mm: [1.5, -1.0, -27.5], thetau_deg: [-108.3628, 29.1746, 0.0]}
    tissue: {name: steel, color: [180, 180, 190], echogenicity: 4.0, attenuation: 20.0, impedance: 45.0}
