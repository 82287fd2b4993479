# walk_quasi_static.yaml with the PID's integral gain at 30 V/(m s), three times its default
# (and below the 1.92 kp = 38 bound of PidParams.ki): the integral removes most of the bias a
# constant COM offset leaves, at the cost of a larger RMS error (README, "Walking").
#   .venv/bin/udv sim walking --compare --params docs/params/walk_quasi_static_pid_ki30.yaml
udv_sim_bridge:
  ros__parameters:
    walk:
      push_rate_hz: 0.0
      ground_step_m: 0.0
      joint_error_rad: 0.0
udv_walking_ctrl:
  ros__parameters:
    pid:
      ki: 30.0
