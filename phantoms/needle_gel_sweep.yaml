name: needle_gel_sweep
description: >
  A uniform gel block (160 x 160 x 180 mm, top face at z = 0) for curvature sweeps of a
  bevel-tip needle: no inclusion, only a far reference point 150 mm straight below the
  entry point, that a 60 mm insertion never passes (the run ends at run.duration).
  Phantom frame: z up, out of the gel; the needle enters at the origin along -z,
  tip frame cTo = {t_mm: [0, 0, 0], thetau_deg: [180, 0, 0]}.
meshes:
  - name: gel
    primitive: {type: box, extents_mm: [160, 160, 180]}
    pose: {t_mm: [0, 0, -90]}
    tissue: {name: gel, stiffness: 2000.0, color: [225, 215, 200], echogenicity: 1.0,
             scatterer_density: 10.0, attenuation: 0.5, impedance: 1.55}
markers:
  points:
    - {name: far, position_mm: [0, 0, -150], radius_mm: 2.5}
