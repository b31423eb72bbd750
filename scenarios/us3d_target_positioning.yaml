# 3-DOF positioning of a 3D ultrasound probe on a lesion by its centroid in the volume (lecture
# part 2, "3D ultrasound": a matrix probe sees a volume; docs/us3d.md). s = p = (x, y, z), the
# centroid of the lesion's voxels in the probe frame (m); L = [−I₃ | [p]×] of a 3D point; IBVS
# u = −λ L⁺ e with L at the current centroid. The probe (box field of view of 40 × 40 × 40 mm,
# 80³ voxels of 0.5 mm, 2.5 MHz, 10 volumes/s) on an ideal robot rests in the gel of
# phantoms/lesion_gel.yaml; the desired volume has the lesion's centroid under the probe axis at
# 22 mm depth, the probe 2 mm into the skin. The start is 8.6 mm away in the features (probe 7 mm
# lateral, 7 mm in elevation, 2 mm deeper, turned 9.0°), the lesion whole in the volume all along.
# The region comes from the label volume (source: labels, the ideal segmentation); with
# `--set features.0.source=image` it is thresholded from the B-mode volume (5-voxel box filter,
# grey level < 110, the connected region nearest the centre): a volume is then synthesised every tick.
#   medvs run scenarios/us3d_target_positioning.yaml                        # converged, 2.8 s simulated
#   medvs run scenarios/us3d_target_positioning.yaml --set features.0.source=image \
#       --out results/us3d_target_positioning_image                          # converged from the B-mode
#   medvs snapshot scenarios/us3d_target_positioning.yaml --out snap/        # volume.npy, view.png
# What to observe: the three e_* columns of timeseries.csv decay exponentially together (L is
# exact); ‖e‖ reaches 0.1 mm at t = 2.8 s; plots/bmode.png shows three orthogonal slices through the
# centroid at the start and at the end. The final pose error stays at 2.5 mm and 9.0°: a centroid
# fixes 3 of the 6 DOF, the start rotation is not corrected, and the probe position that centres
# the lesion under a turned probe is not the desired one.
name: us3d_target_positioning
description: 3D ultrasound probe centring a lesion's centroid in its volume
seed: 0
phantom: lesion_gel
device: {type: us3d, width_mm: 40, depth_mm: 40, elevation_mm: 40, voxel_size_mm: 0.5, rate_hz: 10}
robot: {type: ideal}
features:
  - {type: us3d_target, marker: lesion, source: labels}
controller: {type: p, lambda: 1.5, interaction: current}
start:
  cMo: {t_mm: [7.0, -4.0, -7.0], thetau_deg: [90.0, 0.0, 10.0]}
desired:
  cMo: {t_mm: [0.0, -2.0, 0.0], thetau_deg: [90.0, 0.0, 0.0]}
run: {duration: 6, stop_error: 1.0e-4}
