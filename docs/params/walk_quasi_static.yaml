# Only the quasi-static walking disturbances (docs/parameters.md section 14): the torso COM
# offset and the slow drift force stay at their defaults; pushes, touch-down height errors and
# the joint tracking error are off. Servo latency and load-cell noise stay (they are the robot's).
#   .venv/bin/udv sim walking --compare --params docs/params/walk_quasi_static.yaml
#   .venv/bin/udv launch walk --params docs/params/walk_quasi_static.yaml
udv_sim_bridge:
  ros__parameters:
    walk:
      push_rate_hz: 0.0
      ground_step_m: 0.0
      joint_error_rad: 0.0
