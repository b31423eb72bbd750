name: us3d_needle
description: >
  A straight steel needle (1 mm, 34.9 mm long) in a gel tank (80 x 80 x 60 mm, top face
  z = 0), for the needle features of a 3D ultrasound probe (medvs/feature/ultrasound/volume.py).
  It runs from (-25, -12, -20.8) mm, outside a 40 mm volume, to its tip at (6, 4, -22) mm,
  oblique to both the lateral and the elevation axes of a probe at the top
  (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}) but nearly parallel to its face (2 deg):
  a bright line with a shadow under it, its tip 20 mm deep. A specular needle steeper to the
  beam fades, its echo reflected away from the probe (the coherent sum cancels), as in practice.
meshes:
  - name: tank
    primitive: {type: box, extents_mm: [80, 80, 60]}
    pose: {t_mm: [0, 0, -30]}
    tissue: {name: gel, stiffness: 1000.0, color: [200, 220, 235], echogenicity: 0.5,
             scatterer_density: 10.0, attenuation: 0.3, impedance: 1.5}
  # A cylinder primitive lies along its own z, centred on its pose: at the midpoint of the needle,
  # its z turned onto the needle (thetau from the end points).
  - name: needle
    primitive: {type: cylinder, radius_mm: 0.5, height_mm: 34.90616}
    pose: {t_mm: [-9.5, -4.0, -21.4], thetau_deg: [-42.181433, 81.726527, 0.0]}
    tissue: {name: steel, color: [180, 180, 190], echogenicity: 4.0, attenuation: 20.0, impedance: 45.0}
