# The 4-point IBVS (scenarios/ibvs_4points.yaml) with 0.2 px of pixel noise on the dots:
# 20 seeds × 2 gains, 8 s each (docs/sweeps.md). What to observe in summary.parquet: after 8 s
# the gain λ = 0.8 ends about 8× closer than λ = 0.4 in feature error (final_feature_error_mean)
# and about 1 mm of pose error at the 95th percentile (final_pose_error_mm_p95, against about 8 mm);
# the spread over the seeds (_std) is the noise's alone, since the start pose is the same: about
# σ/f = 0.2 px / 300 px ≈ 6.7e-4 at λ = 0.4 (4 % of its mean), and 17 % of the mean at λ = 0.8,
# where the error is down to the noise's own size (docs/studies/ibvs4_seeds.md).
scenario: ../scenarios/ibvs_4points.yaml
parameters:
  controller.lambda: {grid: [0.4, 0.8]}
  device.pixel_noise: {values: [0.2]}
  run.duration: {values: [8.0]}
seeds: 20
