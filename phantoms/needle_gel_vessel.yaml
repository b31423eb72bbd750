name: needle_gel_vessel
description: >
  The needle_gel block and its 5 mm target at (12, -9, -80) mm, with a vessel that the
  needle must not enter: a 5 mm wide tube along y, 40 mm deep, under the entry point (its
  axis at x = -1.5 mm, z = -40 mm). A needle pushed straight down from the origin enters it
  at 38 mm depth (status obstacle_hit); the arc that steers to the target, which bends
  towards +x, passes 1.5 mm beside it.
  Phantom frame: z up, out of the gel.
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
  - name: vessel
    primitive: {type: cylinder, radius_mm: 2.5, height_mm: 100}
    pose: {t_mm: [-1.5, 0, -40], thetau_deg: [90, 0, 0]}
    tissue: {name: vessel, forbidden: true, stiffness: 500.0, color: [160, 40, 40], echogenicity: 0.02,
             scatterer_density: 10.0, attenuation: 0.15, impedance: 1.61}
markers:
  points:
    - {name: target, position_mm: [12, -9, -80], radius_mm: 2.5}
