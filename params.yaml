# Parameters DVC tracks (dvc.yaml). `dvc repro` passes them to the commands as overrides;
# conf/ and the code are dependencies, since `dvc repro` does not recompose Hydra configs.
profile: cpu          # conf/profile/<profile>.yaml: smoke (minutes), cpu (laptop), paper (GPU)
seed: 0               # initialisation and frame order of the nets, and the validation split
data_seed: 0          # the synthetic twin (data stage)
# Each approach's sweep (below) at `default`: its default point only (the cpu profile: one job
# per approach), or `paper`: the paper's grid (FACTS §5; the report keeps, per approach, the
# point with the lowest mean validation loss).
grid: default
# Where every stream starts (FACTS §4): the twin-pretrained nets of the pretrain stage, the
# stand-in for NYUDv2's (depth streams from `d` as the cpu profile's model.depth_from says).
# For profile=paper point rgb and hha at your NYUDv2 FCN-32s files.
weights: {rgb: data/pretrained/rgb.pt, hha: data/pretrained/hha.pt, d: data/pretrained/d.pt}
# How each stage's multirun is launched (not part of any result).
launch: hydra/launcher=joblib hydra.launcher.n_jobs=2 train.threads=1
# Table I: each approach's sweep (its grid file; `grid` above says how much of it runs) and
# its overrides.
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
