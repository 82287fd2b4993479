# The default (multi-body) plant with each controller's free gains at the best of its grid
# (seeds 0-2, mean of the X and Y RMS ZMP errors):
#   .venv/bin/udv sim walking --tune pid
#   .venv/bin/udv sim walking --tune vufc-adrc-kmeans
# VUFC-ADRC without K-means shares the K-means variant's gains (the paper's ablation: the same
# controller without the grading).
#   .venv/bin/udv sim walking --compare --params docs/params/walk_tuned.yaml
udv_walking_ctrl:
  ros__parameters:
    pid:
      kp: 60.0
      ki: 3.0
      kd: 0.7
    vufc_x:
      k_e: 16.0
      k_ec: 32.0
      k_y: 0.2
    vufc_y:
      k_e: 32.0
      k_ec: 36.0
      k_y: 0.2
    adrc_x:
      td_r: 0.05
    adrc_y:
      td_r: 0.05
