name: icaro_target
description: >
  The target of Palmieri et al. (2012) for ICaRo: a cylinder (110 mm across,
  80 mm high) standing on the floor, with both visual patterns on its top face
  (figures 2 and 6): four black circles (10 mm across) at the corners of a
  60 mm square for the PBVS (PnP on their centroids), and the annulus, a 40 mm
  circle, at the centre for the IBVS. Phantom frame: origin at the centre of
  the top face, z up (out of the face), x and y along the square's edges.
meshes:
  - name: cylinder
    # Its top face 0.05 mm below the markers, as the pad of planar_4dots.
    primitive: {type: cylinder, radius_mm: 55, height_mm: 80}
    pose: {t_mm: [0, 0, -40.05]}
    tissue: {name: plastic, stiffness: 3.0e+9, color: [230, 225, 210]}
markers:
  points:
    - {name: C1, position_mm: [-30, -30, 0], radius_mm: 5}
    - {name: C2, position_mm: [30, -30, 0], radius_mm: 5}
    - {name: C3, position_mm: [30, 30, 0], radius_mm: 5}
    - {name: C4, position_mm: [-30, 30, 0], radius_mm: 5}
  patches:
    # The annulus's outer circle, a regular 64-gon whose moments are those of a
    # 40 mm disc (circumradius 20.016 mm: a 64-gon's area is 0.16 % below its
    # circle's). Its own colour: image mode segments a patch by colour.
    - name: annulus
      color: [30, 30, 160]
      vertices_mm: [
        [20.0161, 0, 0], [19.9197, 1.9619, 0], [19.6315, 3.9049, 0], [19.1542, 5.8104, 0],
        [18.4924, 7.6598, 0], [17.6526, 9.4355, 0], [16.6428, 11.1203, 0], [15.4726, 12.6981, 0],
        [14.1535, 14.1535, 0], [12.6981, 15.4726, 0], [11.1203, 16.6428, 0], [9.4355, 17.6526, 0],
        [7.6598, 18.4924, 0], [5.8104, 19.1542, 0], [3.9049, 19.6315, 0], [1.9619, 19.9197, 0],
        [0, 20.0161, 0], [-1.9619, 19.9197, 0], [-3.9049, 19.6315, 0], [-5.8104, 19.1542, 0],
        [-7.6598, 18.4924, 0], [-9.4355, 17.6526, 0], [-11.1203, 16.6428, 0], [-12.6981, 15.4726, 0],
        [-14.1535, 14.1535, 0], [-15.4726, 12.6981, 0], [-16.6428, 11.1203, 0], [-17.6526, 9.4355, 0],
        [-18.4924, 7.6598, 0], [-19.1542, 5.8104, 0], [-19.6315, 3.9049, 0], [-19.9197, 1.9619, 0],
        [-20.0161, 0, 0], [-19.9197, -1.9619, 0], [-19.6315, -3.9049, 0], [-19.1542, -5.8104, 0],
        [-18.4924, -7.6598, 0], [-17.6526, -9.4355, 0], [-16.6428, -11.1203, 0], [-15.4726, -12.6981, 0],
        [-14.1535, -14.1535, 0], [-12.6981, -15.4726, 0], [-11.1203, -16.6428, 0], [-9.4355, -17.6526, 0],
        [-7.6598, -18.4924, 0], [-5.8104, -19.1542, 0], [-3.9049, -19.6315, 0], [-1.9619, -19.9197, 0],
        [-0, -20.0161, 0], [1.9619, -19.9197, 0], [3.9049, -19.6315, 0], [5.8104, -19.1542, 0],
        [7.6598, -18.4924, 0], [9.4355, -17.6526, 0], [11.1203, -16.6428, 0], [12.6981, -15.4726, 0],
        [14.1535, -14.1535, 0], [15.4726, -12.6981, 0], [16.6428, -11.1203, 0], [17.6526, -9.4355, 0],
        [18.4924, -7.6598, 0], [19.1542, -5.8104, 0], [19.6315, -3.9049, 0], [19.9197, -1.9619, 0]]
