# trajectory_both with five planner options that are off by default switched on and the
# overall gate lowered from the paper's 0.8: the README's "tuned + mirror_needs_top" planner (Planning and
# navigation → Held-out seeds). Its PaRCE row also raises the regional score's z:
#   python -m parce_bench task=navigate planner=trajectory_both_tuned mapper.z=4.0
# Chosen on seeds 0–9; report on later ones (navigation.first_trial=10).
defaults:
  - trajectory_both
  - _self_

horizon_mirror: true
mirror_needs_top: true
lookahead: 1.5
stall_recovery: true
silent_map_response: true
overall_threshold: 0.65
