# Parameters DVC tracks (dvc.yaml). `dvc repro` passes them to the commands as overrides;
# conf/ and the code are dependencies, since `dvc repro` does not recompose Hydra configs.
profile: cpu          # conf/profile/<profile>.yaml: smoke (minutes), cpu (laptop), paper (GPU)
seed: 0
# How each stage's multirun is launched (not part of any result).
launch: hydra/launcher=joblib hydra.launcher.n_jobs=2 train.threads=1
# Table I: each approach's sweep (the paper's grid; `single` runs its default point only)
# and its overrides. The report keeps, per approach, the point with the lowest val loss.
single:
  none_rgb: {sweep: grid_none, overrides: modality=rgb}
  none_d: {sweep: grid_none, overrides: modality=d}
  none_hha: {sweep: grid_none, overrides: modality=hha}
fused:
  early_d: {sweep: grid_early, overrides: fusion=early modality=d}
  early_hha: {sweep: grid_early, overrides: fusion=early modality=hha}
  mid_d: {sweep: grid_mid, overrides: fusion=mid modality=d}
  mid_hha: {sweep: grid_mid, overrides: fusion=mid modality=hha}
  late_prop_d: {sweep: grid_late_prop, overrides: fusion=late_prop modality=d}
  late_prop_hha: {sweep: grid_late_prop, overrides: fusion=late_prop modality=hha}
# Late overlay combines the single-modality runs: colour and `modality`.
overlay:
  late_overlay_d: {sweep: grid_late_overlay, modality: d}
  late_overlay_hha: {sweep: grid_late_overlay, modality: hha}
# Table II: TripNet, HHA and colour on the ground-floor split.
table2: {sweep: table2}
