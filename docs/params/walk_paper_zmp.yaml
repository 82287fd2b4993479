# The paper's ZMP model: the sliders move the ZMP through their displacement only (section 4.2,
# step (4)), without the battery's own acceleration on the rails (the cart-table term of Eq. 15,
# docs/parameters.md section 14). All disturbances at their defaults. Each controller's free
# gains are the best of its grid on this model (seeds 0-2, mean of the X and Y RMS ZMP errors):
#   .venv/bin/udv sim walking --tune pid --params docs/params/walk_paper_zmp.yaml
#   .venv/bin/udv sim walking --tune vufc-adrc-kmeans --params docs/params/walk_paper_zmp.yaml
# (made with this file's udv_sim_bridge section alone). VUFC-ADRC without K-means shares the
# K-means variant's gains (the paper's ablation: the same controller without the grading).
#   .venv/bin/udv sim walking --compare --params docs/params/walk_paper_zmp.yaml
udv_sim_bridge:
  ros__parameters:
    walk:
      slider_zmp: displacement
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
