# Parameters DVC tracks (dvc.yaml). `dvc repro` passes them to the commands as overrides;
# conf/ and the code are dependencies, since `dvc repro` does not recompose Hydra configs.
profile: cpu          # conf/profile/<profile>.yaml: smoke (minutes), cpu (laptop), paper (GPU)
# Each approach is trained once per seed (initialisation of new layers, frame order, dropout,
# validation split) on the same twin, folds and pretrained nets; the report pools the seeds.
# A Hydra sweep list: "0" for a quick look, any number for more.
seeds: 0,1,2,3,4
data_seed: 0          # the synthetic twin (data stage)
floor_limit_m: 1.9    # HHA_2: the floor at most this far below the camera (docs/facts.md §6)
# The SIMD level of every library's kernels (trip_exp/kernels.py): avx2, which any x86-64 CPU
# with AVX2 runs with the same bits (Intel or AMD: MKL_CBWR=COMPATIBLE, MKL's one branch both
# vendors run; scripts/other_cpus.sh), or native (each library at the CPU's widest: faster on
# AVX-512, other fine-tuned nets).
kernels: avx2
# The level the pretrained nets are made at, whatever `kernels` says, and always on the CPU:
# they are every experiment's inputs (the stand-in for the paper's NYUDv2 nets, which every
# reproduction starts from as the same files), like the twin's bytes, not its results; so a
# run at other kernels (or on a GPU) fine-tunes from the same nets (the same bytes on every
# AVX2 CPU checked, real and emulated: docs/reproducibility.md).
pretrain_kernels: avx2
jobs: 2               # worker processes of the data and hha stages (not part of any result)
# Each approach's sweep (below) at `default`: its default point only (the cpu profile: one job
# per approach), or `paper`: the paper's grid (docs/facts.md §5; the report keeps, per approach, the
# point with the lowest mean validation loss).
grid: default
# Where every stream starts (docs/facts.md §4): the twin-pretrained nets of the pretrain stage, the
# stand-in for NYUDv2's (depth streams from `d` as the cpu profile's model.depth_from says).
# For profile=paper point rgb and hha at your NYUDv2 FCN-32s files.
# TripNet starts from its own twin-pretrained AlexNet (the prototype's was ImageNet's).
weights:
  rgb: data/pretrained/rgb.pt
  hha: data/pretrained/hha.pt
  d: data/pretrained/d.pt
  tripnet: data/pretrained/tripnet-rgb.pt
# How each stage's multirun is launched (not part of any result).
launch: hydra/launcher=joblib hydra.launcher.n_jobs=2 train.threads=1
# Table I: one stage per fusion (its grid file is sweeps/grid_<fusion>.yaml; `grid` above says
# how much of it runs), its modalities in one multirun.
table1:
  none: {modality: "rgb,d,hha"}
  early: {modality: "d,hha"}
  mid: {modality: "d,hha"}
  late_prop: {modality: "d,hha"}
# Approaches that combine other approaches' nets (one stage each): their modalities and the
# approach whose runs they read. Late overlay combines the `none` stage's colour and each
# modality's nets.
combine:
  late_overlay: {modality: "d,hha", sources: none}
# Table II (sweeps/table2.yaml): TripNet, HHA and colour on the ground-floor split, one
# multirun (TripNet first: its jobs are the long ones).
table2: {folds: ground_floor, approaches: "tripnet,none_hha,none_rgb"}
