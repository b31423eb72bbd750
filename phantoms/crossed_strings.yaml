name: crossed_strings
description: >
  A water-like gel tank (100 x 80 x 60 mm, top face z = 0) crossed by nylon
  strings 0.5 mm thick: at 15, 25 and 35 mm depth a pair crossing at x = 0 in a
  horizontal plane, at ±45° to the phantom's y axis, so that a transverse slice
  (the plane y = const) cuts each string in a bright dot and the two dots of a
  pair move apart as the slice moves off y = 0 (crossed-wire calibration).
  A probe at the top looks along -z (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}).
meshes:
  - name: tank
    primitive: {type: box, extents_mm: [100, 80, 60]}
    pose: {t_mm: [0, 0, -30]}
    tissue: {name: water_gel, stiffness: 1000.0, color: [200, 220, 235], echogenicity: 0.08,
             scatterer_density: 10.0, attenuation: 0.05, impedance: 1.5}
  - {name: s15a, primitive: {type: cylinder, radius_mm: 0.25, height_mm: 80}, pose: {t_mm: [0, 0, -15], rpy_deg: [90, 0, 45]},
     tissue: {name: nylon, color: [250, 250, 250], echogenicity: 6.0, attenuation: 2.0, impedance: 2.9}}
  - {name: s15b, primitive: {type: cylinder, radius_mm: 0.25, height_mm: 80}, pose: {t_mm: [0, 0, -15], rpy_deg: [90, 0, -45]},
     tissue: {name: nylon, color: [250, 250, 250], echogenicity: 6.0, attenuation: 2.0, impedance: 2.9}}
  - {name: s25a, primitive: {type: cylinder, radius_mm: 0.25, height_mm: 80}, pose: {t_mm: [0, 0, -25], rpy_deg: [90, 0, 45]},
     tissue: {name: nylon, color: [250, 250, 250], echogenicity: 6.0, attenuation: 2.0, impedance: 2.9}}
  - {name: s25b, primitive: {type: cylinder, radius_mm: 0.25, height_mm: 80}, pose: {t_mm: [0, 0, -25], rpy_deg: [90, 0, -45]},
     tissue: {name: nylon, color: [250, 250, 250], echogenicity: 6.0, attenuation: 2.0, impedance: 2.9}}
  - {name: s35a, primitive: {type: cylinder, radius_mm: 0.25, height_mm: 80}, pose: {t_mm: [0, 0, -35], rpy_deg: [90, 0, 45]},
     tissue: {name: nylon, color: [250, 250, 250], echogenicity: 6.0, attenuation: 2.0, impedance: 2.9}}
  - {name: s35b, primitive: {type: cylinder, radius_mm: 0.25, height_mm: 80}, pose: {t_mm: [0, 0, -35], rpy_deg: [90, 0, -45]},
     tissue: {name: nylon, color: [250, 250, 250], echogenicity: 6.0, attenuation: 2.0, impedance: 2.9}}
