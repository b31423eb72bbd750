name: cyst_gel
description: >
  A gel box (100 x 80 x 60 mm, skin = top face) holding a fluid cyst: a cylinder
  of 8 mm radius along the phantom's y axis (so that every transverse slice cuts
  it alike), its axis 18 mm under the skin. The cyst is anechoic and nearly
  lossless (water-like attenuation 0.002 dB/cm/MHz) with the gel's impedance, so
  its only mark below it is the posterior enhancement: the tissue under it is
  brighter by exp(2 (alpha_gel - alpha_cyst) f0 chord). Phantom frame: z up, out
  of the gel; the top face is z = 0 (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]}
  presses 2 mm in).
meshes:
  - name: gel
    primitive: {type: box, extents_mm: [100, 80, 60]}
    pose: {t_mm: [0, 0, -30]}
    tissue: {name: gel, stiffness: 2000.0, color: [225, 215, 200], echogenicity: 1.0,
             scatterer_density: 10.0, attenuation: 0.6, impedance: 1.55}
  - name: cyst
    primitive: {type: cylinder, radius_mm: 8, height_mm: 70}
    pose: {t_mm: [0, 0, -18], thetau_deg: [90, 0, 0]}
    tissue: {name: cyst_fluid, stiffness: 1000.0, color: [60, 80, 140], echogenicity: 0.0,
             scatterer_density: 10.0, attenuation: 0.002, impedance: 1.55}
