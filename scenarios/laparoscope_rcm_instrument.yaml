# Eye-to-hand IBVS of a laparoscopic instrument about its own trocar, as in the lecture's ICube
# example (visual control of laparoscopic instruments): a laparoscope held still by 'holder'
# watches the marker plate of a grasper (phantoms/instrument.yaml) that the 4-DOF RCM robot 'rcm'
# carries through a second trocar, 170 mm to the side. The law commands the instrument's four
# joints through Ŵ = −cVe eJe (the target moves, not the camera: eye_to_hand_instrument's core),
# 8 rows on 4 DOF; the desired view is the plate seen from the joints (0°, 0°, 218 mm, 0°).
# What to observe: the laparoscope does not move; the instrument's shaft turns by 9° and slides
# 23 mm through its trocar, which stays on the shaft's axis to rounding
# (docs/images/laparoscope_rcm_instrument/shaft.png), and the plate reaches its desired view exactly.
name: laparoscope_rcm_instrument
description: a fixed laparoscope servoes an instrument pivoting about its own trocar (eye-to-hand IBVS, 4-DOF RCM)
seed: 0
robots:
  # The laparoscope holder: not commanded, 160 mm above the organ (world z = 0), looking down.
  holder: {type: ideal, start: {t_mm: [0, 0, 160], thetau_deg: [180, 0, 0]}}
  # The instrument holder: its trocar 90 mm above the organ, the shaft entering 20° below the
  # horizontal towards the laparoscope's field (trocar z: Ry(110°) e_z).
  rcm:
    type: rcm
    trocar: {t_mm: [-170, 0, 90], thetau_deg: [0, 110, 0]}
    q0: {tilt_deg: 5, pan_deg: -8, insertion_mm: 195, roll_deg: 30}
    max_cone_deg: 40
    insertion_min_mm: 100
    insertion_max_mm: 260
devices:
  lap: {type: endoscope, mode: ideal, rate_hz: 30, on: holder, pose: {t_mm: [0, 0, 0]}}
# The effector is the jaw tip on the shaft's axis (the phantom's (40, 0, −8) mm), its z along the shaft.
phantom: {name: instrument, on: rcm, pose: {t_mm: [-8, 0, -40], thetau_deg: [0, -90, 0]}}
features:
  - {type: point, device: lap, markers: [M1, M2, M3, M4]}
controller: {type: p, robot: rcm, lambda: 1.0, interaction: current}
# The plate in the laparoscope's frame, from q0 and from the joints (0°, 0°, 218 mm, 0°).
start:
  cMo: {t_mm: [-17.8197, 17.2784, 95.1318], thetau_deg: [-150.3771, -10.6105, -14.0489]}
desired:
  cMo: {t_mm: [0.0014, 0.0000, 123.3620], thetau_deg: [-177.2654, 0.0000, -31.2567]}
run: {duration: 15, stop_error: 1.0e-5}
