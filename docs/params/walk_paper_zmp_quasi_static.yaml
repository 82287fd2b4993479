# The paper's ZMP model (walk_paper_zmp.yaml, the same gains) with only the quasi-static
# disturbances (walk_quasi_static.yaml): pushes, touch-down height errors and the joint tracking
# error off; servo latency and load-cell noise stay.
#   .venv/bin/udv sim walking --compare --params docs/params/walk_paper_zmp_quasi_static.yaml
udv_sim_bridge:
  ros__parameters:
    walk:
      slider_zmp: displacement
      push_rate_hz: 0.0
      ground_step_m: 0.0
      joint_error_rad: 0.0
udv_walking_ctrl:
  ros__parameters:
    pid:
      kp: 2000.0
      ki: 3.0
      kd: 10.0
    vufc_x:
      k_e: 64.0
      k_ec: 128.0
      k_y: 0.2
    vufc_y:
      k_e: 128.0
      k_ec: 144.0
      k_y: 0.2
    adrc_x:
      td_r: 1.0
    adrc_y:
      td_r: 1.0
