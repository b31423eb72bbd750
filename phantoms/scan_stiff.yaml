name: scan_stiff
description: >
  Stiff-tissue scanning phantom (k = 12000 N/m at the skin): a 200 x 160 x 80 mm
  block of soft tissue holding a rib-like cylinder near the surface (bone: high
  impedance and attenuation, so that it shadows what lies under it) and a vessel
  (anechoic lumen) to centre. The rib runs across the body at 25 degrees to the
  phantom's y axis, so that a probe sliding along y sees it drift sideways; the
  vessel runs along y, under the probe's axis at x = 0.
  Phantom frame: z up, out of the skin; the skin is z = 0. A probe at the top
  looks along -z (cTo = {t_mm: [0, -2, 0], thetau_deg: [90, 0, 0]} presses 2 mm
  in, its image plane the phantom's y = 0, its elevation along the phantom's y).
  Meshes listed outside-in. The soft twin is scan_soft.yaml; only the stiffness differs.
meshes:
  - name: body
    primitive: {type: box, extents_mm: [200, 160, 80]}
    pose: {t_mm: [0, 0, -40]}
    tissue: {name: stiff_tissue, stiffness: 12000.0, color: [225, 200, 185], echogenicity: 0.8,
             scatterer_density: 10.0, attenuation: 0.5, impedance: 1.55}
  - name: rib_left
    primitive: {type: cylinder, radius_mm: 4.5, height_mm: 180}
    pose: {t_mm: [-17, 0, -10], rpy_deg: [90, 0, 25]}
    tissue: {name: bone, stiffness: 12000.0, color: [250, 250, 240], echogenicity: 2.0,
             scatterer_density: 10.0, attenuation: 10.0, impedance: 6.0}
  - name: rib_right
    primitive: {type: cylinder, radius_mm: 4.5, height_mm: 180}
    pose: {t_mm: [13, 0, -10], rpy_deg: [90, 0, 25]}
    tissue: {name: bone, stiffness: 12000.0, color: [250, 250, 240], echogenicity: 2.0,
             scatterer_density: 10.0, attenuation: 10.0, impedance: 6.0}
  - name: vessel
    primitive: {type: cylinder, radius_mm: 4, height_mm: 150}
    pose: {t_mm: [0, 0, -32], rpy_deg: [90, 0, 0]}
    tissue: {name: blood, stiffness: 1000.0, color: [120, 20, 30], echogenicity: 0.0,
             scatterer_density: 10.0, attenuation: 0.15, impedance: 1.61}
