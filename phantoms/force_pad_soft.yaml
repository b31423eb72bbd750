name: force_pad_soft
description: >
  A flat soft gel pad, k = 1000 N/m, 120 x 120 x 20 mm, for force control: a probe
  pressed square on it sees the contact spring F = k delta along its axis.
  Phantom frame: z up, out of the pad; the top face is z = -0.05 mm, so that
  the printed dot C at z = 0 stays visible to a camera.
meshes:
  - name: pad
    primitive: {type: box, extents_mm: [120, 120, 20]}
    pose: {t_mm: [0, 0, -10.05]}
    tissue: {name: soft_gel, stiffness: 1000.0, color: [225, 215, 200]}
markers:
  points:
    - {name: C, position_mm: [0, 0, 0], radius_mm: 4}
