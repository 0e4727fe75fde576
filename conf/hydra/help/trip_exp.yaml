# `python -m trip_exp --help`: the app, its groups, the profiles with their measured cost.
app_name: trip_exp
header: |
  trip_exp: one approach of "Multi-Modal Trip Hazard Affordance Detection On Construction
  Sites" (McMahon et al., RA-L 2017) over its cross-validation folds, tracked in MLflow.
  An approach is a fusion (the fusion group below; the paper's are none, early, mid,
  late_overlay, late_prop) of colour with a modality (d: raw depth, hha: HHA); fusion=none
  takes one modality alone (rgb, d or hha).
  Each job is an MLflow run with one child run per fold; a repeated job whose config, data,
  code and starting weights are unchanged is skipped (resume=false reruns it).
footer: |
  == Profiles (profile=...) ==
    smoke  seconds per job, for tests (tiny nets, a 60 x 96 twin)
    cpu    the default: small nets pretrained on the synthetic twin first; Tables I and II
           at 5 seeds in 46 min 21 s on a 2-core CPU (`dvc repro --force`, 2 jobs side by
           side; docs/timing.json says where and when); one
           approach 1-3 min once its nets are pretrained (dvc's data/pretrained, or a warm
           cache), 4-6 min on a fresh cache (it pretrains its two nets first, ~1.5 min each);
           TripNet (model=tripnet, Table II's one fold) ~1 min, ~3-4 on a fresh cache (its AlexNet);
           `dry_run=true` estimates a command from your runs (else the measured rates shipped)
    paper  the paper's setting: 540 x 960, VGG16 at width 1, Caffe SGD; needs a GPU and the
           NYUDv2 weights (model.weights.rgb=... model.weights.hha=...); not measured here

  == Examples ==
    python -m trip_exp fusion=late_prop modality=hha               # one approach, 4 folds
    python -m trip_exp -m fusion=early,mid,late_overlay,late_prop modality=d,hha
    python -m trip_exp +sweep=table1 hydra/launcher=joblib train.threads=1   # Table I
    python -m trip_exp +sweep=grid_mid modality=hha grid=paper      # the paper's grid (16 jobs)
    python -m trip_exp +sweep=table1 dry_run=true                   # what would run, how long
    python -m trip_exp data=trip_dataset data.root=/path/to/K2      # the real data set
    mlflow ui --backend-store-uri sqlite:///<project>/mlflow.db --workers 1   # 127.0.0.1:5000

  How a net is computed (the same net, other rounding; docs/performance.md):
    train.fast_path=false     the plain FCN computation (no trimmed margins, no matmul head)
    train.channels_last=false NCHW activations; both false: benchmarks/train.py's plain loop
    train.stack=folds         an approach's folds as one stacked net (default: on CUDA only)
    train.amp=true            bf16 autocast (CUDA; CPU with AMX or AVX512-BF16): faster,
                              bf16 rounding, other numbers; off by default

  Sweeps: sweeps/README.md. Powered by Hydra (https://hydra.cc); --hydra-help for its flags.
template: |
  ${hydra.help.header}
  == Configuration groups (group=option) ==
  $APP_CONFIG_GROUPS

  == Config (override any key: train.iterations=100) ==
  $CONFIG

  ${hydra.help.footer}
