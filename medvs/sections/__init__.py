"""Plane sections of meshes, shared by the devices that image a plane (2D ultrasound, CT/MRI slices).

- :mod:`~medvs.sections.cut`: where a plane cuts closed meshes (contours with their normals, segments);
- :mod:`~medvs.sections.labels`: label maps of the cuts (even-odd fill);
- :mod:`~medvs.sections.coverage`: partial-area maps of a section (the fraction of each pixel inside);
- :mod:`~medvs.sections.moments`: the moments of a section, and the centroid and orientation algebra;
- :mod:`~medvs.sections.crossings`: thin objects' axes and where they cross the plane;
- :mod:`~medvs.sections.rods`: the pose of a fiducial frame of rods from their crossings.

Below every modality and feature family, above :mod:`medvs.geometry`: it imports only
geometry and :mod:`medvs.errors`.
"""
