# Servoing on four ink dots of a wet, curved mucosal fold (phantoms/wet_mucosa.yaml) in the lit,
# textured, noisy endoscope image, with the tip light 8 mm off the optical axis. The fold's wet
# surface makes a small saturated highlight where its normal bisects the light and view directions:
# on the fold's crest, below the tip. As the tip moves back over the fold, the highlight slides along
# the crest and crosses the dots D2 and D3.
#   medvs run scenarios/endoscope_specular_highlights.yaml                          → converged
#   medvs run scenarios/endoscope_specular_highlights.yaml --set device.extraction=naive  → target_lost
# What to observe: the robust extraction (colour direction, darkness relative to the local mean,
# highlights masked and filled back inside a dot's hull) keeps every dot through the highlight; the
# naive global colour threshold (±10 of the flat colour) finds no dot in the lit image at all.
name: endoscope_specular_highlights
description: IBVS on 4 dots of a wet curved fold, lit endoscope image, a highlight crossing the dots
seed: 0
phantom: wet_mucosa
device:
  type: endoscope
  mode: image
  rate_hz: 25
  appearance:
    model: lit
    lights: [{position: [0.008, 0, 0]}]
robot:
  type: ideal
  max_linear_velocity: 0.02
  max_angular_velocity: 0.5
features:
  - {type: point, markers: [D1, D2, D3, D4]}
controller: {type: p, lambda: 1.0, interaction: current}
start:
  cMo: {t_mm: [1, -11, 55], rpy_deg: [180, 0, 10]}
desired:
  cMo: {t_mm: [0, 0, 40], rpy_deg: [180, 0, 0]}
run: {duration: 8, stop_error: 2.0e-3}
