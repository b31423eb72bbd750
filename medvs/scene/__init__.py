"""The phantom as one pybullet scene that every device shares (:mod:`~medvs.scene.scene`), and the contact
of a probe with its tissue (:mod:`~medvs.scene.contact`).

Below every modality family: the endoscope renders the scene and asks it which markers the tissue
hides, the 2D and 3D probes and the force sensor cast their contact ray in it.
"""
